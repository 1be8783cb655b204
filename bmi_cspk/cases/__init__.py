"""Laboratory and benchmark cases that compare the model with measurements.

* :mod:`bmi_cspk.cases.isolated_building`: the dam-break flow against an
  isolated building (Soares-Frazão & Zech 2007, UCL flume).
"""
