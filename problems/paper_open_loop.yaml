# The article's case designed blind (open loop): the plate repeats one motion every cycle.
# Stability is designed on the (theta, dtheta) modes; in the `paper` model their spectral radius
# cannot go below |cos theta*| (det M = cos^2 theta*, docs/model.md section 5), and the position mode
# is exactly neutral (translation invariance): X is where the orbit sits, not a converging state.
# Units: SI (kg, m, s); angles in degrees where the key says _deg / _degps.
name: paper_open_loop
model: paper                 # paper | rigid (docs/model.md section 4)

object:
  m: 0.3                     # kg
  r: 0.05                    # m, disk radius
  rc: 0.03                   # m, centre-of-mass offset (the article's r')
  # I is not given by the article: we assume a uniform disk, I = m r^2 / 2 = 3.75e-4 kg m^2
  # about the centre of mass. Leave it out to get that default.
  mu: 0.8                    # rubber-coated plate; the article assumes no slip (its roll needs mu ~ 1.3)
  g: 9.81                    # m/s^2

plate:                       # the article's hand-tuned motion; phi = atan2(dy2, dx2) = 84.2 deg is derived
  dt1: 0.1                   # s, rolling duration
  dx1: 0.03                  # m, rolling stroke
  dt2: 0.03                  # s, hop duration
  dx2: 0.005                 # m, hop horizontal stroke
  dy2: 0.0495                # m, hop vertical stroke
  alpha: 0.0002              # m, flight offset of the plate under the disk (Eq. 35)
  y1: 0.7                    # m, plate height at the section
  X0: 0.0                    # m, plate start

bounds:                      # design bounds [min, max]; a parameter left out stays at its value
  dt1: [0.05, 0.30]
  dx1: [-0.06, 0.06]
  dt2: [0.02, 0.06]
  dx2: [-0.02, 0.02]
  dy2: [0.02, 0.08]

limits:                      # realistic for a linear-motor stage; the article's motion meets them
  stroke: 0.30               # m, horizontal travel of one plate motion
  speed: 4.0                 # m/s (article's hop peaks at 3.1)
  accel: 400.0               # m/s^2 (article's hop peaks at 320)
  apex: 1.0                  # m, disk's lowest point above y1 in flight (article: about 0.5)
  n_min: 0.05                # friction cone checked where N >= 0.05 m g

initial:                     # the article's start (Figs. 7, 8, 10)
  theta_deg: 0.0
  dtheta_degps: 0.0
  X: 0.0

target:
  theta_deg: 5.0
  X: 0.0                     # m

feedback: null               # open loop

design:
  objective: jury            # jury | smoothed | bound
