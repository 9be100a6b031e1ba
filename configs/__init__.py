"""The YAML configs (agents, experiments, tuning spaces, ablations), shipped as package data.

No code lives here: the package is the anchor through which the commands find the configs they read by
default in an installed wheel, ``importlib.resources.files("edgefollow.configs")``.
"""
