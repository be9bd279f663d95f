# square_wave_spur: a spur gear pair whose mesh stiffness is a table, the square wave of the contact-ratio
# change (docs/units.md, "Mesh tables in a gear file"): gear-sim bifurcation --gear square_wave_spur.yaml --rpm 2000 20000
#
# The stiffness table ../tables/square_wave_cr1.6.csv (N/m, its header k_N_per_m) is the one of a contact
# ratio 1.6 over a 20 mm face width: 5.0e8 N/m with two tooth pairs in mesh (60 % of the cycle), 2.8e8 N/m
# with one; its mean 4.12e8 N/m is the pair's k0. The table replaces mesh.stiffness and
# mesh.stiffness_variation. Geometry and inertias are those of nasa_spur.yaml (the NASA Glenn rig's 28-tooth
# gears, pitch diameter 88.9 mm) with the face width the table assumes, 20 mm: a solid steel disc
# I = 7850 * pi * 0.020 * 0.04445^4 / 2 = 9.64e-4 kg m^2. The STE, backlash, damping ratio and torque are
# chosen as in nasa_spur.yaml (backlash 40 um, STE 5 um, ratio 0.06) with the torque for about the same
# mean load: fav = (T / r_b) / (b k0) = (68.8 / 0.04177) / (20e-6 * 4.12e8) = 0.2.
name: square_wave_spur
pinion:
  teeth: 28
  base_radius: 41.77 mm
  inertia: 9.64e-4 kg*m^2
gear:
  teeth: 28
  base_radius: 41.77 mm
  inertia: 9.64e-4 kg*m^2
mesh:
  stiffness_table: ../tables/square_wave_cr1.6.csv   # relative to this file
  damping: 0.06
  backlash: 40 um
  ste_amplitude: 5 um
operating:
  torque: 68.8 N*m
  speed: 10000 rpm
