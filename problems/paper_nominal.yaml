# The article's disk as the controllable-range maps take it: the nominal model, proportional event feedback
# on dx1, dx2 designed with the orbit in one NLP, the stage closed. No uncertainty set: a map point is a
# nominal design of seconds (the robust `paper.yaml` costs a couple of minutes a point with its Monte-Carlo;
# results/paper/range_robust/ is its coarse map). docs/model.md section 1.
name: paper_nominal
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

feedback:                    # event feedback p_k = p* + K (s_k - s*) (docs/model.md section 6)
  parameters: [dx1, dx2]
  max_correction: 0.02       # m per unit scaled state error (bounds K)

stage:                       # the stage that carries the plate
  closed: true               # net travel zero at the fixed point (alpha free for it)
  recentre: true             # each return brings the stage back to where it started
