"""URDF files shipped with pinadapt (installed as ``pinadapt.robots``)."""
