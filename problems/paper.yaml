# The article's case (Aoyama, Gu, Takaki, Ishii, ROBOMECH J. 2017), docs/model.md section 1.
# Units: SI (kg, m, s); angles in degrees where the key says _deg / _degps.
name: paper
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

feedback:                    # event feedback p_k = p* + K (m_k - s*) + K_i z_k, z_{k+1} = z_k + e_k (docs/model.md section 8)
  parameters: [dx1, dy2]     # the roll's stroke and the hop's rise: correcting dx2 would push sensing noise
                             # straight into the hop's friction near lift-off (|f|/N ~ 14 |dx2/dy2|)
  max_correction: 0.05       # m per unit scaled state error (bounds K and K_i)
  integral:                  # integral action: zero steady-state error of theta and X under parameter error
    errors: [theta, X]

stage:                       # the stage that carries the plate
  closed: true               # net travel zero at the fixed point (alpha free for it)
  recentre: true             # each return brings the stage back to where it started

uncertainty:                 # what a real machine differs by; the design holds in every corner of it
  rc: 0.10                   # relative error of rc, uniform within +-10 %
  I: 0.10                    # relative error of I
  noise:                     # sensing noise of the section state after each landing, 1 sigma
    theta_deg: 0.5
    dtheta_degps: 5.0
    X: 0.001                 # m
  jitter:                    # the stage's timing jitter, 1 sigma, s
    dt1: 0.001
    dt2: 0.0001
  monte_carlo:               # the check every solve runs (optcycle robustness runs it on any result)
    runs: 20
    cycles: 150
    transient: 30
    seed: 0
  goals:                     # what the Monte-Carlo must show
    survival: 0.975
    slip: 0.01
    theta_err_deg: 0.5
    X_err: 0.002             # m
    excursion: 0.15          # m
    limits: 0.01             # share of cycles in which the corrected plate breaks any limits.* key

design:
  objective: jury            # jury | smoothed | bound (the robust plate NLP minimises the worst copy's radius)
  friction_margin: 0.25      # every copy keeps |f| <= 0.75 mu N: room for the noise's corrections
  rho_max: 0.95              # robust gains: every copy's closed-loop radius certified below this (a Lyapunov barrier)
  defect_weight: 0.1         # keep each scenario's first cycle from s* close to s* (the start-up transient)

simulation:                  # the verifying simulator; a slow loop (not deadbeat) needs the cycles to show it converges
  cycles: 100
