"""Scenarios shipped with the package: small, complete uses of the sampler, each a ``run`` function.

Each module's ``run(...)`` plans a sequence of missions with the uniform or the shrinking
sampler and returns a JSON-ready dict (see ``scenarios/`` for what each one shows).
"""
