"""The method of Platt, Fagg & Grupen (ICRA 2003), as pure numpy and scipy.

The net-wrench errors and their gradients, the "moment subject to force"
composition and the regrasp step (`grasp_math`, paper section 3), virtual
fingers and opposition spaces (`opposition`, section 4), the line search
across probes (`search`), the closing law's pure rules (`closing`) and the
grasp-analysis measures of a final grasp (`grasp_quality`). Nothing here
imports pydrake or any other part of the package: it can be read and tested
alone.
"""
