# nasa_spur: the spur gear pair of the NASA Glenn (Lewis) spur gear fatigue test rig, as a gear file
# (docs/units.md): gear-sim bifurcation --gear nasa_spur.yaml --rpm 2000 20000
#
# Geometry (published): D. P. Townsend, "Surface fatigue life and failure characteristics of EX-53,
# CBS 1000M and AISI 9310 gear materials", NASA TP-2513 (1985), and the rig's later reports: identical
# gears of 28 teeth, diametral pitch 8 (module 3.175 mm), pressure angle 20 deg, pitch diameter
# 88.9 mm (3.5 in), face width 6.35 mm (0.25 in); the rig runs the pinion at 10 000 rpm.
# Derived here, not from the reports:
#   base radius   r_b = 44.45 mm * cos 20 deg = 41.77 mm
#   inertia       solid steel disc of the pitch radius and the face width (hub and shaft left out):
#                 I = rho pi w r^4 / 2 = 7850 * pi * 6.35e-3 * 0.04445^4 / 2 = 3.06e-4 kg m^2
#   stiffness     ISO 6336-1's mean mesh stiffness of spur gears, c_gamma = 20 N/(mm um),
#                 times the face width: k0 = 20 * 6.35 = 127 N/um
# Chosen to sit at the paper's dimensionless point (xi = k1 = 0.06, fe = 0.25, fav ~ 0.2):
#   stiffness variation and damping as ratios 0.06, backlash 40 um (b = 20 um), STE 5 um,
#   input torque 21.2 N m (fav = (21.2 / 0.04177) / (20e-6 * 127e6) = 0.1998).
# Numbers without units are in SI; strings are read with their units (pint).
name: nasa_spur
pinion:
  teeth: 28
  base_radius: 41.77 mm
  inertia: 3.06e-4 kg*m^2
gear:
  teeth: 28
  base_radius: 41.77 mm
  inertia: 3.06e-4 kg*m^2
mesh:
  stiffness: 127 N/um
  stiffness_variation: 0.06     # a ratio of the stiffness (or in N/m, e.g. "7.62 N/um")
  damping: 0.06                 # a damping ratio (or in N s/m, e.g. "400 N*s/m")
  backlash: 40 um               # total backlash 2b along the line of action
  ste_amplitude: 5 um
operating:
  torque: 21.2 N*m              # input torque on the pinion
  speed: 10000 rpm              # pinion speed
