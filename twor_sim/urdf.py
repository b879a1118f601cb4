"""``python -m twor_sim.urdf``: the command line of :mod:`twor_sim.model.urdf` under its documented name."""

from .model.urdf import main

if __name__ == "__main__":
    raise SystemExit(main())
