"""Coupling warpwater's water forces to other simulators.

``warpwater.coupling.newton``: buoyancy and drag for Newton rigid bodies (optional extra
``warpwater[newton]``; Newton is imported only when an adapter is built).
"""
