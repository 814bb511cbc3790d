"""drake_wbgrasp: whole-body grasp control on Drake.

A reference implementation of Platt, Fagg & Grupen, "Extending Fingertip
Grasping to Whole Body Grasping" (ICRA 2003).
"""

__version__ = "0.1.0"
