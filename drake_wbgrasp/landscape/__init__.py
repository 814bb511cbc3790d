"""The error landscape (`python -m drake_wbgrasp.landscape`, docs/kinematic.md):
over a grid of palm poses about the object, in the kinematic world, what the
hand closes to and what each opposition space's error, net force and moment
are there; the answers it gives about the claims, and the searches'
optimality gaps."""
