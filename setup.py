# Installs the Python package src/satloc for catkin (never run setup.py by hand).
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=['satloc', 'satloc.faults', 'satloc.fetch', 'satloc.sim'],
                                 package_dir={'': 'src'}, package_data={'satloc.sim': ['presets/*.yaml']}))
