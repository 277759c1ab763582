"""The simulator: worlds, routes, scenery and traffic in Python; rendering in C++ (satloc._sim)."""
