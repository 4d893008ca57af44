"""optcycle: design stable periodic motions of an active plate that rolls, tosses and catches a
passive disk, as a CasADi / IPOPT nonlinear program, and verify them by independent simulation."""

__version__ = "0.1.0"
