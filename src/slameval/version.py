"""The package's version, alone in a module that imports nothing, so that every layer can say
which slameval made a result without importing the package's public names."""

__version__ = "0.1.0"
