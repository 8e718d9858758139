from setuptools import setup

setup()  # metadata is declarative, in setup.cfg
