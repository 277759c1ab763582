"""satloc: global vehicle localization from stereo, satellite and road maps.

The Python side holds the command-line tools' logic (map bundles, geodesy, evaluation,
simulation front end). The nodes' algorithms live in the C++ core library satloc_core.
"""
