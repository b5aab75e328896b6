#!/usr/bin/env python3
"""Records feric8-like measurement data with Pinocchio, an engine independent
of sylva, with hidden effects and noise, for rehearsing `sylva diagnose` on
data it was not tuned to. Opt-in: needs a Python with `pinocchio` (e.g. the
venv of ../shared/pinocchio-bench); the project's tests do not use it.

    sylva export urdf feric8 --output feric8.urdf
    python3 benches/independent/record.py feric8.urdf --out data.csv \
        --effect coulomb:boom:3000 --effect payload:head:500:1.6,0.3,0 --seed 1

Effects (several allowed):
  coulomb:JOINT:FC[:EPS]       Fc·tanh(qd/EPS) (EPS default 1e-3: nearly sign)
  viscous:JOINT:B              B·qd
  armature:JOINT:IA            reflected inertia on the joint
  payload:LINK:M:X,Y,Z         point mass on the link (joint frame of LINK)
  slope:ROLL_DEG:PITCH_DEG     gravity tilted (terrain)
  stiffness:COORD:SCALE        spring of a base coordinate scaled
  offset_q:JOINT:RAD           angle sensor reads q + RAD
  scale_tau:JOINT:S            torque sensor reads S·tau
  delay_tau:SECONDS            torque channels delayed
  backlash:JOINT:GAP           the actuator drives a drive-side inertia (500
                               kg m^2) that meets the joint through a stiff
                               spring-damper with a dead band of width GAP rad
More kinds (added for the blind rehearsal of session 5):
  stribeck:JOINT:FC:FS:VS[:EPS]  (FC + (FS-FC) exp(-(qd/VS)^2)) tanh(qd/EPS)
  posfric:JOINT:FC0:FC1[:EPS]  Coulomb level depends on the angle:
                               max(0, FC0 + FC1 q) tanh(qd/EPS)
  quad:JOINT:C                 velocity-squared damping C qd |qd|
  progstiff:COORD:A            progressive base spring k dx (1 + A dx^2)
                               (dx = q - rest; A in 1/m^2 or 1/rad^2)
  basedamp:COORD:SCALE         damping b of a base spring-damper scaled
  linkmass:LINK:MS:DX,DY,DZ[:IS]  mass of the body of joint LINK times MS,
                               its centre of mass moved by (DX,DY,DZ) m in
                               the joint frame, rotational inertia about the
                               COM times IS (default MS)
  tau_offset:JOINT:B           torque channel reads tau + B (constant bias)
  gravity:SCALE                gravity magnitude of the truth times SCALE
  delay_q:SECONDS              angle channels delayed (read q(t - SECONDS))
More kinds (added for the second blind rehearsal of session 5):
  tyre:X:Y:SCALE               the stiffness of ONE tyre, the one at (X, Y) m in
                               the base frame, times SCALE. The nominal base
                               springs are four equal tyres at (+-1.8, +-1.1) m
                               of kt = k_bounce / 4 (k_pitch = 4 kt 1.8^2,
                               k_roll = 4 kt 1.1^2). Extra generalized force
                               (SCALE - 1) kt dz J, dz = bounce - X pitch + Y roll,
                               J = (1, -X, Y) on (bounce, pitch, roll). Tyre
                               force at the home pose unchanged (preload kept),
                               damping unchanged.
  loadfric:JOINT:FC0:MU[:EPS]  load-dependent Coulomb friction (seal friction
                               growing with pressure): (FC0 + MU |tau_act|)
                               tanh(qd/EPS), tau_act the actuator torque of
                               JOINT at that instant (EPS default 1e-3)
  lowpass_tau:SECONDS          every torque channel read through a first-order
                               low-pass y' = (tau - y)/SECONDS, y(0) = tau(0),
                               integrated with the dynamics (RK4, same step)
  flex:JOINT:K:C:JM[:SENSOR]   series elasticity: the actuator torque drives a
                               drive-side inertia JM (kg m^2) that meets the
                               joint through a torsional spring K (N m/rad) and
                               damper C (N m s/rad), no dead band. SENSOR =
                               drive (default): the angle channel and the PD
                               read the drive-side angle (encoder on the
                               motor/pinion); link: they read the link angle.
                               Torque channel = actuator torque (drives JM).
                               The reaction of JM's acceleration on the base is
                               neglected (JM is tiny next to the link).
More kinds (added for the fourth blind round, session 7):
  asymcoulomb:JOINT:FCP:FCN[:EPS]  direction-dependent Coulomb friction (a
                               hydraulic cylinder whose seals rub harder
                               extending than retracting): level FCP while
                               qd > 0, FCN while qd < 0, smoothly:
                               0.5 (FCP + FCN) tanh(qd/EPS)
                               + 0.5 (FCP - FCN) |tanh(qd/EPS)|
                               (EPS default 1e-3); FCP, FCN >= 0
More kinds (added for the fifth blind round, session 7):
  asymviscous:JOINT:BP:BN      direction-dependent viscous friction (a
                               hydraulic circuit whose return path is more
                               throttled one way): BP qd while qd > 0, BN qd
                               while qd < 0, i.e. exactly
                               0.5 (BP + BN) qd + 0.5 (BP - BN) |qd|
                               (continuous, zero at rest); BP, BN >= 0
  scale_q:JOINT:S              angle sensor with a gain error: the angle
                               channel reads S q (q measured from the home
                               zero, applied before offset_q, i.e. reads
                               S q + offset). Recording only: the machine
                               (controller) is unaffected, like offset_q
  drift_tau:JOINT:B0:B1        torque channel bias drifting linearly in time
                               (thermal drift of a pressure transducer):
                               reads tau + B0 + B1 t  (B1 in N m/s)
  payload_step:LINK:M:X,Y,Z:T0[:TR]  a point mass M (kg) at (X,Y,Z) in the
                               joint frame of LINK is picked up during the
                               record: its mass ramps smoothly (half cosine)
                               from 0 at T0 to M at T0 + TR (TR default
                               0.5 s). The inertia of LINK in the truth is
                               updated at every evaluation of the dynamics
                               (the Mdot qd reaction of the growing mass is
                               not modelled; small for a slow ramp)
  mount:ROLL_DEG:PITCH_DEG     crane pillar mounted tilted on the chassis (a
                               bent chassis / mounting plate): the rotation of
                               the placement of the swing joint in its parent
                               (the chassis, or the world for feric5) is
                               pre-multiplied by rpy(ROLL, PITCH, 0); gravity
                               and the chassis itself unchanged, so only the
                               crane sees a tilted gravity direction
More kinds (added for session 9):
  jspring:JOINT:K:Q0           a joint spring on any coordinate (a boom balance
                               / gas spring, hose stiffness on a passive
                               joint): generalized force K (q - Q0) added to
                               the truth (K in N m/rad or N/m, Q0 in rad or m,
                               q from the home zero); the nominal model has none
  gainslope_tau:JOINT:S        torque channel whose gain changes along the
                               stroke (a cylinder lever-arm error): reads
                               tau (1 + S q), q the true joint position (no
                               noise, offset or scale) at that sample; applied
                               with scale_tau, after delay_tau. Recording only
More kinds (added for the eighth blind round):
  ripple:JOINT:A:PERIOD:PHASE  a torque ripple periodic in the joint angle
                               (cogging / pinion eccentricity of a slewing
                               drive, uneven tooth mesh): generalized force
                               A sin(2 pi q / PERIOD + PHASE) added to the
                               truth's joint force (A in N m, PERIOD in rad,
                               PHASE in rad, q the true angle from the home
                               zero); conservative, no velocity dependence
  xtalk_tau:TO:FROM:C          cross-talk between torque channels (a
                               calibration matrix with an off-diagonal term,
                               a shared pressure line): channel TO reads
                               tau_TO + C tau_FROM, both the true actuator
                               torques of that sample; applied first, before
                               delay_tau / scale_tau / gainslope / offsets and
                               before noise. Recording only
More kinds (added for the ninth blind round; all new):
  liftoff                      unilateral tyre contact: the base's springs and
                               dampers are four equal tyres at (+-1.8, +-1.1) m
                               (kt = k_bounce/4, bt = b_bounce/4, preloads P_i
                               the min-norm split of the nominal preload); the
                               ground can only push: a tyre whose force
                               P_i - kt dz_i - bt dz_i' would turn negative
                               lifts off and carries nothing (dz_i = bounce -
                               X pitch + Y roll); the nominal model is linear
  sink:X:Y:DEPTH:TAU           the ground under the tyre at (X, Y) gives way
                               during the record (soft soil settling): that
                               tyre's ground contact drops by
                               s(t) = DEPTH (1 - exp(-t/TAU)) m, so its force is
                               P_i - kt (dz_i + s) - bt dz_i'; the chassis
                               tilts accordingly (the base angles are
                               measured, the ground under the tyre is not)
  warmup:JOINT:KIND:END:START:TAU  friction that changes during the record as
                               the oil / seals warm up: KIND viscous (level x
                               qd) or coulomb (level x tanh(qd/1e-3)); level(t)
                               = END + (START - END) exp(-t/TAU); added to the
                               truth's joint force (the nominal has none)
  bearingfric:JOINT:MUR[:EPS]  plain-bearing friction of a (passive) joint
                               that grows with the force the joint transmits:
                               Coulomb level MUR |f| (MUR = friction
                               coefficient x bearing radius, m; |f| the norm of
                               the linear force through the joint from
                               Pinocchio's RNEA at the current acceleration,
                               one fixed-point pass), times tanh(qd/EPS), EPS
                               default 1e-3
  hangload:LINK:M:X,Y,Z:L:C    a load the nominal model holds rigidly as a
                               point mass M at (X,Y,Z) in the joint frame of
                               LINK really hangs from that point on a sling of
                               length L: the truth has the mass taken off LINK
                               and two extra unmeasured revolute joints at the
                               point (a Cardan suspension, axes horizontal and
                               perpendicular at the home pose, the first one
                               perpendicular to LINK's x), a point mass M (with
                               0.05 M kg m^2 about its centre) hanging L below,
                               damping C N m s/rad on both; the hanging angles
                               are not recorded
  lag_tau_ch:JOINT:T           first-order lag of ONE torque channel (its
                               transducer's filter), integrated like
                               lowpass_tau; overrides lowpass_tau there
  delay_tau_ch:JOINT:SECONDS   ONE torque channel delayed (a channel on
                               another bus / sampled later), after delay_tau
  delay_q_ch:JOINT:SECONDS     ONE angle channel delayed (a sensor on a
                               wireless / slower node), after delay_q
  quant_q:JOINT:LSB            angle channel quantised (an encoder or ADC of
                               resolution LSB rad, or m): the written value,
                               noise included, rounded to a multiple of LSB
  clip_tau:JOINT:LO:HI         torque channel saturates at the range of its
                               transducer: written value (noise included)
                               clipped to [LO, HI]
  clock:S                      the logger's sample clock differs from the one
                               its time stamps assume: stamps are k / RATE but
                               the samples were taken every 1 / (RATE S) s of
                               true time (stamped time = S x true time); the
                               true record lasts DURATION / S
  droprows:FRAC                a fraction FRAC of the rows (not the first or
                               last) is missing from the file (a logger
                               dropping samples), chosen by a generator seeded
                               from --seed
  nan_q:J1,J2,..:RATE:MAXLEN   packet losses of a sensor node: about RATE
                               bursts per second, each 1..MAXLEN samples long,
                               where the listed angle channels are written as
                               NaN (the same rows for all of them)
More kinds (added for the tenth blind round; all new):
  boomflex:LINK:H:K:C          an elastic boom: LINK bends, lumped as an
                               unmeasured revolute hinge H m along LINK's x
                               axis (about LINK's own joint axis, z), with
                               stiffness K (N m/rad) and damping C (N m s/rad);
                               LINK's body and every child of LINK sit
                               outboard of the hinge (the inner part is
                               massless). The angle sensor of LINK reads the
                               root, the child's sensor reads the angle
                               between the bent tip and the child. The truth
                               is rebuilt with the hinge (its coordinate kept
                               last in the state vector); the record starts
                               at the static deflection
  cushion:JOINT:QC:DIR:C2:W    end-of-stroke cushioning of a cylinder: when
                               JOINT moves towards its end (DIR = +1: towards
                               larger q, -1: smaller) past QC, the cushion
                               spear throttles the outflow: force
                               DIR C2 s(u) v^2 for v = DIR qd > 0 (orifice:
                               pressure ~ flow^2), 0 when leaving the end (the
                               check valve bypasses); u = DIR (q - QC),
                               s = smoothstep of u / W (0 at u <= 0, 1 at
                               u >= W); added to the truth's joint force
  hyst_tau:JOINT:H             hysteresis of a torque channel's transducer
                               (pressure transducer / load cell): the channel
                               reads a Prandtl-Ishlinskii operator of the
                               torque (the mean of 24 play operators of
                               half-widths uniformly in (0, H)): after a long
                               rising run it reads tau - H/2, after a long
                               falling run tau + H/2, with smooth parabolic
                               branches in between; applied to the actuator
                               torque samples after cross-talk, before the
                               delays / gains / offsets / noise. Recording only
  eccentric_q:JOINT:E:N:PHASE  geared angle encoder with an eccentric disc /
                               measuring wheel: the angle channel reads
                               q + E sin(N q + PHASE) (q from the home zero,
                               E in rad of the joint, N the encoder turns per
                               joint radian's 2 pi); applied first, before the
                               delays, gain, offset and noise. Recording only
                               (the controller reads the true angle)
  play_q:JOINT:GAP             play in the linkage of an angle sensor: the
                               sensor shaft (held by its own friction) follows
                               the joint only when the clearance is taken up:
                               the channel reads the play operator
                               y_k = min(max(y_{k-1}, q_k - GAP/2), q_k + GAP/2),
                               y_0 = q_0, on the samples; applied first.
                               Recording only
  spikes_tau:JOINT:RATE:AMP    electromagnetic interference in a torque
                               channel: about RATE spikes per second (Poisson),
                               each 1 or 2 samples long, adding +-AMP x
                               U(0.5, 1) (random sign) to the written value,
                               after the noise; own generator (seed + 104729)
  hold_q:JOINT:RN:PHASE:LAT    angle channel on a slow sensor node: the node
                               samples the angle (with the angle noise) at
                               times PHASE + m / RN of the logger's clock, the
                               value reaches the logger LAT s later, and the
                               logger writes the newest value it holds at each
                               row (sample-and-hold, stale rows); after the
                               other angle-channel effects; the node's noise
                               is drawn by an own generator (seed + 15485863)
  relief:JOINT:LO:HI:OV        pressure-relief valves of JOINT's cylinder: the
                               force the actuator can deliver is limited: a
                               commanded torque beyond HI (below LO) delivers
                               HI + OV (tau - HI) (LO + OV (tau - LO)), OV the
                               relief's pressure override; the torque channel
                               reads the delivered torque (the transducers see
                               the real pressure), the truth is driven by it.
                               The machine's dynamics stay those of the
                               nominal model: only the motion changes
More kinds (added for the eleventh blind round; all new):
  wind:V:DIRDEG:GI:TG          a gusty wind field over the machine (one per
                               record): horizontal, mean speed V m/s blowing
                               towards the world direction DIRDEG (deg from
                               world x towards y); longitudinal gusts of
                               standard deviation GI V and lateral ones of
                               0.8 GI V, von Karman spectra of integral time
                               scale TG s (length V TG), each a sum of 60
                               cosines (frequencies log-spaced 0.005..2 Hz,
                               random phases from seed + 31337); acts only
                               through `windarea` entries
  windarea:LINK:CDA:X,Y,Z[:AXIS]  a body exposed to the wind: drag area
                               Cd A (m^2) with its centre of pressure at
                               (X,Y,Z) in the joint frame of LINK; the drag
                               0.5 rho Cd A |v| v (rho = 1.225 kg/m^3) of the
                               air velocity relative to that point (wind minus
                               the point's velocity); AXIS x|y|z: a slender
                               member along that axis of the joint frame (cross
                               flow: the component of the relative velocity
                               along the member is dropped), none (default): a
                               bluff body. Generalized force J^T F from
                               Pinocchio's joint Jacobian at the point
  gearloss:JOINT:ETAF:ETAB[:PEPS[:EPS]]  power-flow dependent friction of a
                               gear (slewing gearbox / pinion): the actuator
                               torque tau (the channel's, at the joint)
                               drives the joint through a gear of efficiency
                               ETAF while tau qd > 0 (loss (1 - ETAF) |tau|)
                               and is back-driven (the load drives the motor)
                               while tau qd < 0 (loss (1/ETAB - 1) |tau|);
                               blended by w = (1 + tanh(tau qd / PEPS))/2
                               (PEPS in W, default 100), the loss times
                               tanh(qd/EPS) (EPS default 1e-3) added to the
                               truth's joint force; tau at that instant, like
                               loadfric
  padfric:JOINT:MU:LTIP[:EPS]  friction of the slide pads of a telescopic
                               (prismatic) section: the inner section bears on
                               a pad at its root (the joint frame's origin)
                               and on one at the outer section's mouth, LTIP
                               - q along the axis (LTIP: the mouth's distance
                               from the root at q = 0; the overlap clamped at
                               0.05 m); the two pads carry the transverse
                               force and bending moment transmitted through
                               the joint (Pinocchio's RNEA at the current
                               acceleration, one fixed-point pass, like
                               bearingfric), R_B = (m_perp x a)/L, R_A =
                               f_perp - R_B; friction MU (|R_A| + |R_B|)
                               tanh(qd/EPS) (EPS default 1e-3)
  drain:LINK:DM:X,Y,Z:T0:T1    a load that drains during the record (concrete
                               discharged from a skip, a water tank emptying):
                               the truth's LINK loses a point mass DM at
                               (X,Y,Z) in its joint frame at a constant rate
                               between T0 and T1 (the rate ramped in and out
                               over 0.5 s, raised cosines centred at T0, T1);
                               the nominal model holds the full load. The mass
                               leaves with the velocity of the body, so no
                               reaction force (exact: no dM/dt qd term)
  drift_q:JOINT:D:TAU          thermal drift of an angle sensor warming up:
                               the channel reads q + D (1 - exp(-t/TAU)) (t the
                               stamped time), after offset_q. Recording only
  miscount_q:JOINT:LSB:RATE:NMAX  an incremental encoder that loses counts (a
                               noisy A/B line, pulses too fast for the
                               counter): loss events occur as a Poisson
                               process in the distance travelled, RATE events
                               per rad (or m) of motion, evaluated per sample
                               step; each loses 1..NMAX counts (uniform) of
                               LSB rad in the direction of motion, so the
                               reading falls behind by a growing staircase;
                               own generator (seed + 27644437); applied to the
                               sensed angle after eccentric_q / play_q,
                               before delays, gain, offset and noise.
                               Recording only
  softsat_tau:JOINT:K:S        a torque channel whose transducer / amplifier
                               saturates softly: linear up to |tau| = K, then
                               sign(tau) (K + (S - K) tanh((|tau| - K)/(S - K)))
                               (slope 1 at the knee, never beyond S); applied
                               to the actuator torque after cross-talk and
                               hysteresis, before delays / gains / offsets /
                               noise. Recording only
More kinds (added for the twelfth blind round; all new):
  lugre:JOINT:FC:FS:VS:S0:S1[:S2]  dynamic (LuGre) friction with presliding and
                               frictional memory (the stick-slip of a slewing
                               ring or of a cylinder's seals): a bristle
                               deflection z (rad or m) per joint, an extra
                               state integrated with the dynamics (RK4, same
                               step), z(0) = 0,
                                 z' = qd - S0 |qd| z / g(qd),
                                 g(v) = FC + (FS - FC) exp(-(v/VS)^2),
                               friction S0 z + S1 z' + S2 qd added to the
                               truth's joint force (S0 bristle stiffness in
                               N m/rad or N/m, S1 its damping, S2 an extra
                               viscous term, default 0; FC > 0, FS >= FC,
                               VS > 0). Sliding steadily it is g(v) sign(v)
                               (Coulomb FC with a Stribeck rise to FS below
                               VS); after a reversal the friction turns over a
                               presliding travel of the order of FC/S0 rather
                               than with the sign of the speed, and a joint
                               at rest holds up to about FS elastically
  ground:LINK:X,Y,Z:ZG:K:D:MU[:VT]  a tool point touching the ground (or a log
                               pile, a load bunk): the point P at (X,Y,Z) m in
                               the joint frame of LINK meets a horizontal
                               surface at world height ZG m; while P is below
                               it (penetration d = ZG - z_P > 0) the surface
                               pushes it up with a Hunt-Crossley force
                               Fn = max(0, K d (1 - D z_P')) (K in N/m; D in
                               s/m: soil damping that grows with the
                               penetration, so the force is continuous at
                               touch-down; no adhesion) and rubs against its
                               horizontal velocity v_t with Coulomb friction
                               -MU Fn v_t / sqrt(|v_t|^2 + VT^2) (VT default
                               0.01 m/s); generalized force J^T F from the
                               point Jacobian of Pinocchio (as windarea)
                               applied to the truth; the nominal has no
                               contact. Several allowed; not with boomflex
  hose:J1:J2:K:R:Q0[:C]        a hose bundle spanning two joints (clamped on
                               the parent of J1 and on the child of J2, led in
                               free loops past both pivots): to first order
                               its elastic energy is K s^2 / 2 and its
                               internal damping C s'^2 / 2 with
                               s = q1 + R q2 - Q0 (q from the home zero; R the
                               share of J2's angle in the bundle's bending, Q0
                               its relaxed configuration), i.e. generalized
                               forces K s + C s' on J1 and R (K s + C s') on
                               J2 added to the truth: a joint spring-damper
                               coupling the two joints (off-diagonal
                               stiffness R K); K in N m/rad, C in N m s/rad
                               (default 0). Several allowed
Generic machines (ninth round): the actuated coordinates are read from the
URDF's joint comments, Coulomb levels and armatures from its header comment;
--amp J=A, --gain J=KP,KD and --ref-offset J=Q set the reference amplitude,
the PD gains and a mean position of the reference (ramped in and out with the
window) for coordinates that feric's defaults do not cover.
The spring-dampers, friction and preload of the URDF comment are applied
(F = k (q - rest) + b qd + preload on the left side of M qdd + ... = tau).
"""
import argparse, math, re, sys
import numpy as np
import pinocchio as pin


def text_count(text, what):
    return text.count(what)


def parse_springs(urdf_text):
    springs = {}
    for m in re.finditer(r"^\s+(\w+): k = ([-\d.e+]+) [^,]*, b = ([-\d.e+]+) [^,]*, rest = ([-\d.e+]+) [^,]*, preload = ([-\d.e+]+)", urdf_text, re.M):
        springs[m.group(1)] = tuple(float(m.group(i)) for i in range(2, 6))
    visc = {m.group(1): float(m.group(2)) for m in re.finditer(r"^\s+(\w+): viscous = ([-\d.e+]+)", urdf_text, re.M)}
    if len(springs) != text_count(urdf_text, "preload ="):
        sys.exit("could not read every spring-damper line of the URDF comment")
    g = re.search(r"gravity .*: \[([^\]]+)\]", urdf_text)
    gravity = [float(x) for x in g.group(1).split(",")]
    return springs, visc, gravity


def parse_generic(urdf_text):
    """Coulomb levels (with their smoothing), armatures and actuated joints."""
    coul = {}
    for m in re.finditer(r"^\s+(\w+): viscous = [-\d.e+]+ [^,\n]*, coulomb = ([-\d.e+]+) [^(\n]*\(smooth sign tanh\(qd/([-\d.e+]+)\)\)", urdf_text, re.M):
        coul[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    for m in re.finditer(r"^\s+(\w+): coulomb = ([-\d.e+]+) [^(\n]*\(smooth sign tanh\(qd/([-\d.e+]+)\)\)", urdf_text, re.M):
        coul[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    if text_count(urdf_text, "coulomb =") != len(coul):
        sys.exit("could not read every Coulomb level of the URDF comment")
    arm = {}
    am = re.search(r"armature \(reflected rotor inertia added to M_ii\):(.*?)constant joint force offsets", urdf_text, re.S)
    if am and "none" not in am.group(1).split("\n")[0]:
        for m in re.finditer(r"^\s+(\w+): ([-\d.e+]+) kg", am.group(1), re.M):
            arm[m.group(1)] = float(m.group(2))
    actuated = re.findall(r"<!-- (\w+): (?:revolute|prismatic) actuated -->", urdf_text)
    return coul, arm, actuated


def kv_list(items, what):
    out = {}
    for s in items:
        if "=" not in s:
            sys.exit(f"{what} needs JOINT=VALUE: {s}")
        k, v = s.split("=", 1)
        out[k] = [float(x) for x in v.split(",")]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("urdf")
    ap.add_argument("--out", required=True)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--step", type=float, default=2.5e-4)
    ap.add_argument("--noise-q", type=float, default=2e-5)
    ap.add_argument("--noise-tau", type=float, default=0.002, help="fraction of each channel's RMS")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--effect", action="append", default=[])
    ap.add_argument("--trajectory-seed", type=int, default=7)
    ap.add_argument("--amp", action="append", default=[], help="JOINT=A reference amplitude (rad or m)")
    ap.add_argument("--gain", action="append", default=[], help="JOINT=KP,KD PD gains")
    ap.add_argument("--ref-offset", action="append", default=[], help="JOINT=Q mean of the reference")
    ap.add_argument("--header", default=None,
                    help="first line of the CSV (default: names the engine and the effects; "
                         "give a neutral one for a blind rehearsal)")
    a = ap.parse_args()

    text = open(a.urdf).read()
    springs, visc, gravity = parse_springs(text)
    coul0, arm0, actuated_urdf = parse_generic(text)
    truth = pin.buildModelFromUrdf(a.urdf)
    nominal = pin.buildModelFromUrdf(a.urdf)
    names = list(nominal.names)[1:]
    idx = {n: i for i, n in enumerate(names)}
    for m in (truth, nominal):
        m.gravity.linear = np.array(gravity)
        for j, ia in arm0.items():
            m.armature[idx[j]] += ia
    fric = {}  # joint -> (fc, eps)
    extra_visc = {}
    stiff_scale = {}
    q_offset = np.zeros(len(names))
    tau_scale = {}
    delay = 0.0
    backlash = {}
    stribeck = {}  # joint -> (fc, fs, vs, eps)
    posfric = {}  # joint -> (fc0, fc1, eps)
    quad = {}
    progstiff = {}
    damp_scale = {}
    tau_offset = {}
    gscale = 1.0
    qdelay = 0.0
    tyres = []  # (x, y, scale)
    loadfric = {}  # joint -> (fc0, mu, eps)
    lp_tau = 0.0
    flex = {}  # joint -> (K, C, JM)
    asym = {}  # joint -> (fcp, fcn, eps)
    asymv = {}  # joint -> (bp, bn)
    q_scale = {}  # joint -> S
    drift = {}  # joint -> (b0, b1)
    psteps = []  # (jid, M, c, t0, tr)
    jspring = {}  # joint -> (K, Q0)
    gain_slope = {}  # joint -> S
    ripple = {}  # joint -> (A, period, phase)
    xtalk = []  # (to, from, C)
    # ninth round
    liftoff = False
    sinks = []  # (x, y, depth, tau)
    warm = []  # (joint, kind, end, start, tau)
    bearing = {}  # joint -> (mur, eps)
    hang = []  # (link, M, c, L, C)
    lag_ch = {}  # joint -> T
    delay_tau_ch = {}  # joint -> s
    delay_q_ch = {}  # joint -> s
    quant = {}  # joint -> lsb
    clip = {}  # joint -> (lo, hi)
    clock = 1.0
    droprows = 0.0
    nanq = []  # (joints, rate, maxlen)
    # tenth round
    boomflex = []  # (link, h, K, C)
    cushion = []  # (joint, qc, dir, c2, w)
    hyst = {}  # joint -> H
    ecc = {}  # joint -> (E, N, phase)
    playq = {}  # joint -> gap
    spikes = {}  # joint -> (rate, amp)
    holdq = {}  # joint -> (rate, phase, latency)
    relief = {}  # joint -> (lo, hi, override)
    # eleventh round
    windfield = None  # (V, dir_deg, gi, tg)
    windareas = []  # (link, cda, c, axis)
    gearloss = {}  # joint -> (etaf, etab, peps, eps)
    pads = {}  # joint -> (mu, ltip, eps)
    drains = []  # (jid, dm, c, t0, t1)
    drift_q = {}  # joint -> (D, tau)
    miscount = {}  # joint -> (lsb, rate, nmax)
    softsat = {}  # joint -> (K, S)
    # twelfth round
    lugre = {}  # joint -> (FC, FS, VS, S0, S1, S2)
    grounds = []  # (link, c, zg, K, D, mu, vt)
    hoses = []  # (j1, j2, K, R, Q0, C)
    for e in a.effect:
        p = e.split(":")
        kind = p[0]
        if kind == "coulomb":
            fric[p[1]] = (float(p[2]), float(p[3]) if len(p) > 3 else 1e-3)
        elif kind == "viscous":
            extra_visc[p[1]] = float(p[2])
        elif kind == "armature":
            truth.armature[idx[p[1]]] += float(p[2])
        elif kind == "payload":
            jid = truth.getJointId(p[1])
            c = np.array([float(x) for x in p[3].split(",")])
            truth.inertias[jid] = truth.inertias[jid] + pin.Inertia(float(p[2]), c, np.zeros((3, 3)))
        elif kind == "slope":
            r, pt = math.radians(float(p[1])), math.radians(float(p[2]))
            gmag = np.linalg.norm(gravity)
            R = pin.rpy.rpyToMatrix(r, pt, 0.0)
            truth.gravity.linear = R.T @ np.array([0, 0, -gmag])
        elif kind == "stiffness":
            stiff_scale[p[1]] = float(p[2])
        elif kind == "offset_q":
            q_offset[idx[p[1]]] = float(p[2])
        elif kind == "scale_tau":
            tau_scale[p[1]] = float(p[2])
        elif kind == "delay_tau":
            delay = float(p[1])
        elif kind == "backlash":
            backlash[p[1]] = float(p[2])
        elif kind == "stribeck":
            stribeck[p[1]] = (float(p[2]), float(p[3]), float(p[4]), float(p[5]) if len(p) > 5 else 1e-3)
        elif kind == "posfric":
            posfric[p[1]] = (float(p[2]), float(p[3]), float(p[4]) if len(p) > 4 else 1e-3)
        elif kind == "quad":
            quad[p[1]] = float(p[2])
        elif kind == "progstiff":
            progstiff[p[1]] = float(p[2])
        elif kind == "basedamp":
            damp_scale[p[1]] = float(p[2])
        elif kind == "linkmass":
            jid = truth.getJointId(p[1])
            I0 = truth.inertias[jid]
            ms = float(p[2])
            d = np.array([float(x) for x in p[3].split(",")])
            is_ = float(p[4]) if len(p) > 4 else ms
            truth.inertias[jid] = pin.Inertia(I0.mass * ms, I0.lever + d, I0.inertia * is_)
        elif kind == "tau_offset":
            tau_offset[p[1]] = float(p[2])
        elif kind == "gravity":
            gscale = float(p[1])
        elif kind == "delay_q":
            qdelay = float(p[1])
        elif kind == "tyre":
            tyres.append((float(p[1]), float(p[2]), float(p[3])))
        elif kind == "loadfric":
            loadfric[p[1]] = (float(p[2]), float(p[3]), float(p[4]) if len(p) > 4 else 1e-3)
        elif kind == "lowpass_tau":
            lp_tau = float(p[1])
        elif kind == "asymviscous":
            asymv[p[1]] = (float(p[2]), float(p[3]))
            if asymv[p[1]][0] < 0 or asymv[p[1]][1] < 0:
                sys.exit(f"asymviscous levels must be >= 0: {e}")
        elif kind == "scale_q":
            q_scale[p[1]] = float(p[2])
            if p[1] not in idx:
                sys.exit(f"{p[1]} is not a coordinate of this model")
        elif kind == "drift_tau":
            drift[p[1]] = (float(p[2]), float(p[3]))
        elif kind == "payload_step":
            jid = truth.getJointId(p[1])
            if jid >= truth.njoints:
                sys.exit(f"{p[1]} is not a joint of this model")
            c = np.array([float(x) for x in p[3].split(",")])
            psteps.append((jid, float(p[2]), c, float(p[4]), float(p[5]) if len(p) > 5 else 0.5))
        elif kind == "mount":
            jid = truth.getJointId("swing")
            Rt = pin.rpy.rpyToMatrix(math.radians(float(p[1])), math.radians(float(p[2])), 0.0)
            M0 = truth.jointPlacements[jid]
            truth.jointPlacements[jid] = pin.SE3(Rt @ M0.rotation, M0.translation)
        elif kind == "flex":
            flex[p[1]] = (float(p[2]), float(p[3]), float(p[4]), p[5] if len(p) > 5 else "drive")
            if flex[p[1]][3] not in ("drive", "link"):
                sys.exit(f"flex sensor must be drive or link: {e}")
        elif kind == "asymcoulomb":
            asym[p[1]] = (float(p[2]), float(p[3]), float(p[4]) if len(p) > 4 else 1e-3)
            if asym[p[1]][0] < 0 or asym[p[1]][1] < 0:
                sys.exit(f"asymcoulomb levels must be >= 0: {e}")
        elif kind == "jspring":
            if len(p) != 4:
                sys.exit(f"jspring needs JOINT:K:Q0: {e}")
            if p[1] not in idx:
                sys.exit(f"{p[1]} is not a coordinate of this model")
            jspring[p[1]] = (float(p[2]), float(p[3]))
        elif kind == "gainslope_tau":
            if len(p) != 3:
                sys.exit(f"gainslope_tau needs JOINT:S: {e}")
            if p[1] not in idx:
                sys.exit(f"{p[1]} is not a coordinate of this model")
            if p[1] not in actuated_urdf:
                sys.exit(f"gainslope_tau: {p[1]} has no torque channel")
            gain_slope[p[1]] = float(p[2])
        elif kind == "ripple":
            if len(p) != 5:
                sys.exit(f"ripple needs JOINT:A:PERIOD:PHASE: {e}")
            if p[1] not in idx:
                sys.exit(f"{p[1]} is not a coordinate of this model")
            ripple[p[1]] = (float(p[2]), float(p[3]), float(p[4]))
        elif kind == "xtalk_tau":
            if len(p) != 4:
                sys.exit(f"xtalk_tau needs TO:FROM:C: {e}")
            for j in (p[1], p[2]):
                if j not in actuated_urdf or j not in idx:
                    sys.exit(f"xtalk_tau: {j} has no torque channel")
            xtalk.append((p[1], p[2], float(p[3])))
        elif kind == "liftoff":
            liftoff = True
        elif kind == "sink":
            sinks.append((float(p[1]), float(p[2]), float(p[3]), float(p[4])))
        elif kind == "warmup":
            if len(p) != 6 or p[2] not in ("viscous", "coulomb") or p[1] not in idx:
                sys.exit(f"warmup needs JOINT:viscous|coulomb:END:START:TAU: {e}")
            warm.append((p[1], p[2], float(p[3]), float(p[4]), float(p[5])))
        elif kind == "bearingfric":
            if p[1] not in idx:
                sys.exit(f"{p[1]} is not a coordinate of this model")
            bearing[p[1]] = (float(p[2]), float(p[3]) if len(p) > 3 else 1e-3)
        elif kind == "hangload":
            if len(p) != 6:
                sys.exit(f"hangload needs LINK:M:X,Y,Z:L:C: {e}")
            hang.append((p[1], float(p[2]), np.array([float(x) for x in p[3].split(",")]), float(p[4]), float(p[5])))
        elif kind == "lag_tau_ch":
            lag_ch[p[1]] = float(p[2])
        elif kind == "delay_tau_ch":
            delay_tau_ch[p[1]] = float(p[2])
        elif kind == "delay_q_ch":
            delay_q_ch[p[1]] = float(p[2])
        elif kind == "quant_q":
            quant[p[1]] = float(p[2])
        elif kind == "clip_tau":
            clip[p[1]] = (float(p[2]), float(p[3]))
        elif kind == "clock":
            clock = float(p[1])
        elif kind == "droprows":
            droprows = float(p[1])
        elif kind == "nan_q":
            nanq.append((p[1].split(","), float(p[2]), int(p[3])))
        elif kind == "boomflex":
            if len(p) != 5:
                sys.exit(f"boomflex needs LINK:H:K:C: {e}")
            boomflex.append((p[1], float(p[2]), float(p[3]), float(p[4])))
        elif kind == "cushion":
            if len(p) != 6 or p[1] not in idx or float(p[3]) not in (1.0, -1.0):
                sys.exit(f"cushion needs JOINT:QC:DIR(+1|-1):C2:W: {e}")
            cushion.append((p[1], float(p[2]), float(p[3]), float(p[4]), float(p[5])))
        elif kind == "hyst_tau":
            if len(p) != 3:
                sys.exit(f"hyst_tau needs JOINT:H: {e}")
            hyst[p[1]] = float(p[2])
        elif kind == "eccentric_q":
            if len(p) != 5 or p[1] not in idx:
                sys.exit(f"eccentric_q needs JOINT:E:N:PHASE: {e}")
            ecc[p[1]] = (float(p[2]), float(p[3]), float(p[4]))
        elif kind == "play_q":
            if len(p) != 3 or p[1] not in idx:
                sys.exit(f"play_q needs JOINT:GAP: {e}")
            playq[p[1]] = float(p[2])
        elif kind == "spikes_tau":
            if len(p) != 4:
                sys.exit(f"spikes_tau needs JOINT:RATE:AMP: {e}")
            spikes[p[1]] = (float(p[2]), float(p[3]))
        elif kind == "hold_q":
            if len(p) != 5 or p[1] not in idx:
                sys.exit(f"hold_q needs JOINT:RN:PHASE:LAT: {e}")
            holdq[p[1]] = (float(p[2]), float(p[3]), float(p[4]))
        elif kind == "relief":
            if len(p) != 5:
                sys.exit(f"relief needs JOINT:LO:HI:OV: {e}")
            relief[p[1]] = (float(p[2]), float(p[3]), float(p[4]))
        elif kind == "wind":
            if len(p) != 5 or windfield is not None:
                sys.exit(f"wind needs V:DIRDEG:GI:TG, once: {e}")
            windfield = (float(p[1]), float(p[2]), float(p[3]), float(p[4]))
        elif kind == "windarea":
            if len(p) not in (4, 5) or (len(p) == 5 and p[4] not in ("x", "y", "z", "none")):
                sys.exit(f"windarea needs LINK:CDA:X,Y,Z[:x|y|z|none]: {e}")
            ax = None if len(p) == 4 or p[4] == "none" else np.eye(3)["xyz".index(p[4])]
            windareas.append((p[1], float(p[2]), np.array([float(x) for x in p[3].split(",")]), ax))
        elif kind == "gearloss":
            if len(p) not in (4, 5, 6) or p[1] not in idx:
                sys.exit(f"gearloss needs JOINT:ETAF:ETAB[:PEPS[:EPS]]: {e}")
            gearloss[p[1]] = (float(p[2]), float(p[3]), float(p[4]) if len(p) > 4 else 100.0,
                              float(p[5]) if len(p) > 5 else 1e-3)
            if not (0.0 < gearloss[p[1]][0] <= 1.0 and 0.0 < gearloss[p[1]][1] <= 1.0):
                sys.exit(f"gearloss efficiencies must be in (0, 1]: {e}")
        elif kind == "padfric":
            if len(p) not in (4, 5) or p[1] not in idx:
                sys.exit(f"padfric needs JOINT:MU:LTIP[:EPS]: {e}")
            pads[p[1]] = (float(p[2]), float(p[3]), float(p[4]) if len(p) > 4 else 1e-3)
        elif kind == "drain":
            if len(p) != 6:
                sys.exit(f"drain needs LINK:DM:X,Y,Z:T0:T1: {e}")
            jid = truth.getJointId(p[1])
            if jid >= truth.njoints:
                sys.exit(f"{p[1]} is not a joint of this model")
            drains.append((jid, float(p[2]), np.array([float(x) for x in p[3].split(",")]), float(p[4]), float(p[5])))
            if not drains[-1][4] > drains[-1][3] + 1.0:
                sys.exit(f"drain: T1 must exceed T0 by more than 1 s: {e}")
        elif kind == "drift_q":
            if len(p) != 4 or p[1] not in idx:
                sys.exit(f"drift_q needs JOINT:D:TAU: {e}")
            drift_q[p[1]] = (float(p[2]), float(p[3]))
        elif kind == "miscount_q":
            if len(p) != 5 or p[1] not in idx:
                sys.exit(f"miscount_q needs JOINT:LSB:RATE:NMAX: {e}")
            miscount[p[1]] = (float(p[2]), float(p[3]), int(p[4]))
        elif kind == "softsat_tau":
            if len(p) != 4:
                sys.exit(f"softsat_tau needs JOINT:K:S: {e}")
            softsat[p[1]] = (float(p[2]), float(p[3]))
            if not 0.0 < softsat[p[1]][0] < softsat[p[1]][1]:
                sys.exit(f"softsat_tau needs 0 < K < S: {e}")
        elif kind == "lugre":
            if len(p) not in (7, 8) or p[1] not in idx:
                sys.exit(f"lugre needs JOINT:FC:FS:VS:S0:S1[:S2]: {e}")
            lugre[p[1]] = tuple(float(x) for x in p[2:7]) + (float(p[7]) if len(p) > 7 else 0.0,)
            fc_, fs_, vs_, s0_, s1_, s2_ = lugre[p[1]]
            if not (fc_ > 0.0 and fs_ >= fc_ and vs_ > 0.0 and s0_ > 0.0 and s1_ >= 0.0 and s2_ >= 0.0):
                sys.exit(f"lugre needs FC > 0, FS >= FC, VS > 0, S0 > 0, S1 >= 0, S2 >= 0: {e}")
        elif kind == "ground":
            if len(p) not in (7, 8):
                sys.exit(f"ground needs LINK:X,Y,Z:ZG:K:D:MU[:VT]: {e}")
            if truth.getJointId(p[1]) >= truth.njoints:
                sys.exit(f"ground: {p[1]} is not a joint of this model")
            grounds.append((p[1], np.array([float(x) for x in p[2].split(",")]), float(p[3]), float(p[4]),
                            float(p[5]), float(p[6]), float(p[7]) if len(p) > 7 else 0.01))
            if not (grounds[-1][3] > 0.0 and grounds[-1][4] >= 0.0 and grounds[-1][5] >= 0.0 and grounds[-1][6] > 0.0):
                sys.exit(f"ground needs K > 0, D >= 0, MU >= 0, VT > 0: {e}")
        elif kind == "hose":
            if len(p) not in (6, 7) or p[1] not in idx or p[2] not in idx or p[1] == p[2]:
                sys.exit(f"hose needs J1:J2:K:R:Q0[:C], two different coordinates: {e}")
            hoses.append((p[1], p[2], float(p[3]), float(p[4]), float(p[5]), float(p[6]) if len(p) > 6 else 0.0))
            if hoses[-1][2] < 0.0 or hoses[-1][5] < 0.0:
                sys.exit(f"hose needs K >= 0 and C >= 0: {e}")
        else:
            sys.exit(f"unknown effect {e}")
    for name in list(stiff_scale) + list(progstiff) + list(damp_scale):
        if name not in springs:
            sys.exit(f"{name} is not a spring-damper coordinate of this model")
    for name in list(fric) + list(extra_visc) + list(stribeck) + list(posfric) + list(quad) + list(backlash) + list(asym) + list(asymv) \
            + list(delay_q_ch) + list(quant) + [j for (js, _, _) in nanq for j in js]:
        if name not in idx:
            sys.exit(f"{name} is not a coordinate of this model")
    for name in list(lag_ch) + list(delay_tau_ch) + list(clip) + list(hyst) + list(spikes) + list(relief) \
            + list(gearloss) + list(softsat):
        if name not in actuated_urdf:
            sys.exit(f"{name} has no torque channel")
    truth.gravity.linear = gscale * truth.gravity.linear
    for j in list(drift):
        if j not in actuated_urdf or j not in idx:
            sys.exit(f"drift_tau: {j} has no torque channel")
    n = len(names)
    # hanging loads: extra unmeasured joints of the truth (appended at the end)
    hang_dofs = []  # (index in the truth's q, damping)
    for (lname, hm, hc, hl, hcd) in hang:
        jid = truth.getJointId(lname)
        if jid >= truth.njoints:
            sys.exit(f"hangload: {lname} is not a joint of this model")
        dp = truth.inertias[jid].toDynamicParameters() - pin.Inertia(hm, hc, np.zeros((3, 3))).toDynamicParameters()
        truth.inertias[jid] = pin.Inertia.FromDynamicParameters(dp)
        dtmp = truth.createData()
        pin.forwardKinematics(truth, dtmp, pin.neutral(truth))
        Rl = dtmp.oMi[jid].rotation
        down = Rl.T @ (truth.gravity.linear / np.linalg.norm(truth.gravity.linear))
        a1 = np.cross(down, np.array([1.0, 0.0, 0.0]))
        if np.linalg.norm(a1) < 1e-6:
            a1 = np.cross(down, np.array([0.0, 1.0, 0.0]))
        a1 /= np.linalg.norm(a1)
        a2 = np.cross(a1, down)
        a2 /= np.linalg.norm(a2)
        j1 = truth.addJoint(jid, pin.JointModelRevoluteUnaligned(a1[0], a1[1], a1[2]), pin.SE3(np.eye(3), hc), lname + "_sling1")
        truth.appendBodyToJoint(j1, pin.Inertia.Zero(), pin.SE3.Identity())
        j2 = truth.addJoint(j1, pin.JointModelRevoluteUnaligned(a2[0], a2[1], a2[2]), pin.SE3.Identity(), lname + "_sling2")
        truth.appendBodyToJoint(j2, pin.Inertia(hm, hl * down, 0.05 * hm * np.eye(3)), pin.SE3.Identity())
        hang_dofs += [(truth.joints[j1].idx_v, hcd), (truth.joints[j2].idx_v, hcd)]
    # elastic boom: the truth rebuilt with an unmeasured hinge in LINK; its
    # coordinate is kept last in our state vector (tperm maps ours -> truth's)
    flex_dofs = []  # (our index, K, C)
    tperm = None
    if boomflex:
        if len(boomflex) > 1 or hang or psteps or bearing or drains or pads or windareas or grounds:
            sys.exit("boomflex: one only, and not with hangload, payload_step, bearingfric, drain, padfric or windarea")
        (bl_name, bh, bK, bC) = boomflex[0]
        jb = truth.getJointId(bl_name)
        if jb >= truth.njoints or truth.joints[jb].shortname() != "JointModelRZ":
            sys.exit(f"boomflex: {bl_name} is not a revolute joint about its z axis")
        new = pin.Model()
        new.name = truth.name
        new.gravity = truth.gravity
        mapj = {0: 0}
        shift = np.array([bh, 0.0, 0.0])
        flex_new = None
        for j in range(1, truth.njoints):
            par = truth.parents[j]
            plc = truth.jointPlacements[j]
            if par == jb:
                plc = pin.SE3(plc.rotation, plc.translation - shift)
            jid = new.addJoint(mapj[par], truth.joints[j], plc, truth.names[j])
            if j == jb:
                new.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
                flex_new = new.addJoint(jid, pin.JointModelRZ(), pin.SE3(np.eye(3), shift), bl_name + "_flex")
                I0 = truth.inertias[jb]
                new.appendBodyToJoint(flex_new, pin.Inertia(I0.mass, I0.lever - shift, I0.inertia), pin.SE3.Identity())
                mapj[j] = flex_new
            else:
                new.appendBodyToJoint(jid, truth.inertias[j], pin.SE3.Identity())
                mapj[j] = jid
        old_nv = truth.nv
        tperm = np.zeros(old_nv + 1, dtype=int)
        arm = np.zeros(old_nv + 1)
        for j in range(1, truth.njoints):
            jn = mapj[j] if j != jb else new.getJointId(bl_name)
            tperm[truth.joints[j].idx_v] = new.joints[jn].idx_v
            arm[new.joints[jn].idx_v] = truth.armature[truth.joints[j].idx_v]
        tperm[old_nv] = new.joints[flex_new].idx_v
        new.armature = arm
        truth = new
        flex_dofs.append((old_nv, bK, bC))
        print(f"boomflex: hinge {bh} m along {bl_name}, K = {bK:g}, C = {bC:g}; truth order {list(new.names)[1:]}")
    nt = truth.nv

    def T_(v):  # our order -> the truth's
        if tperm is None:
            return v
        w = np.empty_like(v)
        w[tperm] = v
        return w

    def O_(v):  # the truth's order -> ours
        return v if tperm is None else v[tperm]
    base_inertia = {jid: truth.inertias[jid].copy() for (jid, _, _, _, _) in psteps + drains}  # copy: the binding returns a reference

    def drain_frac(t, t0, t1, b=0.25):  # share drained: the integral of a rate ramped in/out over 2b
        def H(u):
            if u <= -b:
                return 0.0
            if u >= b:
                return u
            return 0.5 * (u + b) - (b / math.pi) * math.sin(math.pi * (u + b) / (2 * b))
        return (H(t - t0) - H(t - t1)) / (t1 - t0)

    def set_payload_steps(t):  # inertia of the links that pick up a mass
        acc = dict(base_inertia)
        for (jid, m, c, t0, tr) in psteps:
            s = 0.0 if t <= t0 else (1.0 if t >= t0 + tr else 0.5 - 0.5 * math.cos(math.pi * (t - t0) / tr))
            if s > 0.0:
                acc[jid] = acc[jid] + pin.Inertia(m * s, c, np.zeros((3, 3)))
        for (jid, dm, c, t0, t1) in drains:
            s = drain_frac(t, t0, t1)
            if s > 0.0:
                acc[jid] = pin.Inertia.FromDynamicParameters(
                    acc[jid].toDynamicParameters() - pin.Inertia(dm * s, c, np.zeros((3, 3))).toDynamicParameters())
        for jid, I in acc.items():
            truth.inertias[jid] = I
    td, nd = truth.createData(), nominal.createData()
    # wind field (eleventh round): gusts as sums of cosines, deterministic in t
    wind_j = []
    if windareas and windfield is None:
        sys.exit("windarea needs a wind:V:DIRDEG:GI:TG field")
    if windfield is not None:
        if not windareas:
            sys.exit("wind needs at least one windarea")
        wV, wdir, wgi, wtg = windfield
        wr = np.random.default_rng(a.seed + 31337)
        wf = np.geomspace(0.005, 2.0, 60)
        dwf = np.gradient(wf)
        xu = wf * wtg
        Su = 4.0 * wtg / (1.0 + 70.8 * xu ** 2) ** (5.0 / 6.0)
        Sv = 4.0 * wtg * (1.0 + 755.2 * xu ** 2) / (1.0 + 283.2 * xu ** 2) ** (11.0 / 6.0)
        au, av = np.sqrt(2.0 * Su * dwf), np.sqrt(2.0 * Sv * dwf)
        au *= wgi * wV / math.sqrt(float(np.sum(au ** 2)) / 2.0)
        av *= 0.8 * wgi * wV / math.sqrt(float(np.sum(av ** 2)) / 2.0)
        phu, phv = wr.uniform(0, 2 * math.pi, len(wf)), wr.uniform(0, 2 * math.pi, len(wf))
        e_u = np.array([math.cos(math.radians(wdir)), math.sin(math.radians(wdir)), 0.0])
        e_v = np.array([-e_u[1], e_u[0], 0.0])
        for (lname, cda, c, ax) in windareas:
            jid = truth.getJointId(lname)
            if jid >= truth.njoints:
                sys.exit(f"windarea: {lname} is not a joint of this model")
            wind_j.append((jid, cda, c, ax))
        wdata = truth.createData()
        wind_log = {"fmax": 0.0}

    def wind_vel(t):
        u = wV + float(np.sum(au * np.cos(2 * math.pi * wf * t + phu)))
        v = float(np.sum(av * np.cos(2 * math.pi * wf * t + phv)))
        return u * e_u + v * e_v

    def wind_force(q, qd, t):
        """generalized force of the wind on the truth (our order), and the drag forces."""
        qT, vT = T_(q), T_(qd)
        pin.computeJointJacobians(truth, wdata, qT)
        w = wind_vel(t)
        Q = np.zeros(nt)
        Fs = []
        for (jid, cda, c, ax) in wind_j:
            Mj = wdata.oMi[jid]
            J = pin.getJointJacobian(truth, wdata, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            r = Mj.rotation @ c
            vj = J @ vT
            vrel = w - (vj[:3] + np.cross(vj[3:], r))
            if ax is not None:
                e_ = Mj.rotation @ ax
                vrel = vrel - float(vrel @ e_) * e_
            F = 0.5 * 1.225 * cda * float(np.linalg.norm(vrel)) * vrel
            Q += J[:3].T @ F + J[3:].T @ np.cross(r, F)
            Fs.append(F)
        return O_(Q), Fs
    # ground contact of tool points (twelfth round)
    ground_j = [(truth.getJointId(lname), c, zg, K, D, mu, vt) for (lname, c, zg, K, D, mu, vt) in grounds]
    if ground_j:
        gdata = truth.createData()

    def ground_force(q, qd):
        """generalized force of the ground contacts on the truth (our order), the contact
        forces (world) and the penetrations."""
        qT, vT = T_(q), T_(qd)
        pin.computeJointJacobians(truth, gdata, qT)
        Q = np.zeros(nt)
        Fs, pens = [], []
        for (jid, c, zg, K, D, mu, vt) in ground_j:
            Mj = gdata.oMi[jid]
            r = Mj.rotation @ c
            pen = zg - float(Mj.translation[2] + r[2])
            pens.append(pen)
            if pen <= 0.0:
                Fs.append(np.zeros(3))
                continue
            J = pin.getJointJacobian(truth, gdata, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            vj = J @ vT
            v = vj[:3] + np.cross(vj[3:], r)
            fn = max(0.0, K * pen * (1.0 - D * float(v[2])))
            vh = v[:2]
            ft = -mu * fn * vh / math.sqrt(float(vh @ vh) + vt * vt)
            F = np.array([ft[0], ft[1], fn])
            Q += J[:3].T @ F + J[3:].T @ np.cross(r, F)
            Fs.append(F)
        return O_(Q), Fs, pens
    actuated = [j for j in actuated_urdf if j in idx]
    act = [idx[j] for j in actuated]

    # reference: sum of sines per actuated joint, starting and ending at rest
    rng = np.random.default_rng(a.trajectory_seed)
    amp = {"swing": 0.5, "boom": 0.25, "stick": 0.35}
    amp.update({k: v[0] for k, v in kv_list(a.amp, "--amp").items()})
    roff = {k: v[0] for k, v in kv_list(a.ref_offset, "--ref-offset").items()}
    comps = {}
    for j in actuated:
        w = 2 * math.pi * rng.uniform(0.05, 0.5, 4)
        ph = rng.uniform(0, 2 * math.pi, 4)
        c = rng.uniform(0.4, 1.0, 4)
        comps[j] = (w, ph, c / c.sum() * amp[j])
    T = a.duration / clock  # true duration (clock: the stamps run S times the true time)

    def window(t):  # smooth start and end
        r = 2.0
        if t < r:
            return 0.5 - 0.5 * math.cos(math.pi * t / r)
        if t > T - r:
            return 0.5 - 0.5 * math.cos(math.pi * (T - t) / r)
        return 1.0

    def ref(t):
        qr, qdr = np.zeros(n), np.zeros(n)
        h = 1e-5
        for j in actuated:
            w, ph, c = comps[j]
            o = roff.get(j, 0.0)
            f = lambda s: window(s) * (float(np.sum(c * (np.sin(w * s + ph) - np.sin(ph)))) + o)
            qr[idx[j]] = f(t)
            qdr[idx[j]] = (f(t + h) - f(t - h)) / (2 * h)
        return qr, qdr

    kp = {"swing": 4e5, "boom": 4e6, "stick": 2e6}
    kd = {"swing": 8e4, "boom": 6e5, "stick": 3e5}
    for k, v in kv_list(a.gain, "--gain").items():
        kp[k], kd[k] = v[0], v[1]

    kt = springs["bounce"][0] / 4.0 if (tyres or liftoff or sinks) else 0.0
    # four-tyre base (liftoff, sink): tyres at (+-1.8, +-1.1), preload split
    tyre4 = [(1.8, 1.1), (1.8, -1.1), (-1.8, 1.1), (-1.8, -1.1)]
    if liftoff or sinks:
        bt = springs["bounce"][1] / 4.0
        Jt = np.zeros((4, n))
        for k, (tx, ty) in enumerate(tyre4):
            Jt[k, idx["bounce"]], Jt[k, idx["pitch"]], Jt[k, idx["roll"]] = 1.0, -tx, ty
        for name, xx in (("pitch", 1.8), ("roll", 1.1)):
            if abs(springs[name][0] - 4 * kt * xx * xx) > 1e-6 * springs[name][0] or \
                    abs(springs[name][1] - 4 * bt * xx * xx) > 1e-6 * springs[name][1]:
                sys.exit(f"the {name} spring-damper is not four equal tyres at (+-1.8, +-1.1)")
        pre = np.zeros(n)
        for name in ("bounce", "pitch", "roll"):
            pre[idx[name]] = springs[name][3]
        # -sum_i P_i J_i = preload (min-norm split over the four tyres)
        P_t = np.linalg.lstsq(-Jt.T, pre, rcond=None)[0]
        if np.any(P_t <= 0):
            sys.exit(f"a tyre carries no preload: {P_t}")
        print("tyre preloads (FL, FR, RL, RR) N:", [float(f"{v:.6g}") for v in P_t])
        sink_k = []
        for (sx, sy, sd, stau) in sinks:
            ks = [k for k, (tx, ty) in enumerate(tyre4) if abs(tx - sx) < 1e-9 and abs(ty - sy) < 1e-9]
            if not ks:
                sys.exit(f"sink: no tyre at ({sx}, {sy}); tyres at {tyre4}")
            sink_k.append((ks[0], sd, stau))
    tyre_min = [np.inf]  # smallest tyre force met (liftoff / sink)
    lifted = [0, 0]  # samples with a tyre off the ground, samples

    def tyre_extra(q, qd, t):
        """truth - nominal generalized force of the four-tyre base."""
        dz = Jt @ q
        dzd = Jt @ qd
        s = np.zeros(4)
        for (k, sd, stau) in sink_k:
            s[k] += sd * (1.0 - math.exp(-t / stau))
        F_lin = P_t - kt * dz - bt * dzd
        F = F_lin - kt * s
        if liftoff:
            F = np.maximum(F, 0.0)
        return -(F - F_lin) @ Jt, F

    def joint_force(q, qd, tau_act=None, t=0.0):
        f = np.zeros(nt)
        for name, (k, b, rest, pre) in springs.items():
            i = idx[name]
            dx = q[i] - rest
            f[i] = k * stiff_scale.get(name, 1.0) * dx * (1.0 + progstiff.get(name, 0.0) * dx * dx) \
                + b * damp_scale.get(name, 1.0) * qd[i] + pre
        for (tx, ty, sc) in tyres:  # after the springs (they assign f[i])
            J = np.zeros(nt)
            J[idx["bounce"]], J[idx["pitch"]], J[idx["roll"]] = 1.0, -tx, ty
            dz = float(J @ q)
            f += (sc - 1.0) * kt * dz * J
        if liftoff or sinks:
            fe, _ = tyre_extra(q[:n], qd[:n], t)
            f[:n] += fe
        for name, (kj, q0j) in jspring.items():  # after the springs (they assign f[i])
            f[idx[name]] += kj * (q[idx[name]] - q0j)
        for name, b in visc.items():
            f[idx[name]] += b * qd[idx[name]]
        for name, (fc0, eps0) in coul0.items():
            f[idx[name]] += fc0 * math.tanh(qd[idx[name]] / eps0)
        for name, b in extra_visc.items():
            f[idx[name]] += b * qd[idx[name]]
        for name, (fc, eps) in fric.items():
            f[idx[name]] += fc * math.tanh(qd[idx[name]] / eps)
        for name, (fc, fs, vs, eps) in stribeck.items():
            v = qd[idx[name]]
            f[idx[name]] += (fc + (fs - fc) * math.exp(-(v / vs) ** 2)) * math.tanh(v / eps)
        for name, (fc0, fc1, eps) in posfric.items():
            i = idx[name]
            f[i] += max(0.0, fc0 + fc1 * q[i]) * math.tanh(qd[i] / eps)
        for name, (fcp, fcn, eps) in asym.items():
            th = math.tanh(qd[idx[name]] / eps)
            f[idx[name]] += 0.5 * (fcp + fcn) * th + 0.5 * (fcp - fcn) * abs(th)
        for name, (bp, bn) in asymv.items():
            v = qd[idx[name]]
            f[idx[name]] += 0.5 * (bp + bn) * v + 0.5 * (bp - bn) * abs(v)
        for name, (ra, rp, rph) in ripple.items():
            f[idx[name]] += ra * math.sin(2.0 * math.pi * q[idx[name]] / rp + rph)
        for name, c in quad.items():
            v = qd[idx[name]]
            f[idx[name]] += c * v * abs(v)
        for name, (fc0, mu, eps) in loadfric.items():
            i = idx[name]
            ta = 0.0 if tau_act is None else abs(tau_act[i])
            f[i] += (fc0 + mu * ta) * math.tanh(qd[i] / eps)
        for (name, wk, wend, wstart, wtau) in warm:
            i = idx[name]
            lev = wend + (wstart - wend) * math.exp(-t / wtau)
            f[i] += lev * (qd[i] if wk == "viscous" else math.tanh(qd[i] / 1e-3))
        for name, (etaf, etab, peps, eps) in gearloss.items():
            i = idx[name]
            ta = 0.0 if tau_act is None else float(tau_act[i])
            wgt = 0.5 * (1.0 + math.tanh(ta * qd[i] / peps))
            f[i] += (wgt * (1.0 - etaf) + (1.0 - wgt) * (1.0 / etab - 1.0)) * abs(ta) * math.tanh(qd[i] / eps)
        if wind_j:
            f -= wind_force(q, qd, t)[0]
        if ground_j:
            f -= ground_force(q, qd)[0]
        for (j1, j2, hk, hr, hq0, hc) in hoses:  # after the springs (they assign f[i])
            i1, i2 = idx[j1], idx[j2]
            fh = hk * (q[i1] + hr * q[i2] - hq0) + hc * (qd[i1] + hr * qd[i2])
            f[i1] += fh
            f[i2] += hr * fh
        for (iv, cd) in hang_dofs:
            f[iv] += cd * qd[iv]
        for (iv, kf, cf) in flex_dofs:
            f[iv] += kf * q[iv] + cf * qd[iv]
        for (name, qc, dr, c2, w) in cushion:
            i = idx[name]
            u = min(max(dr * (q[i] - qc) / w, 0.0), 1.0)
            v = dr * qd[i]
            if u > 0.0 and v > 0.0:
                f[i] += dr * c2 * u * u * (3.0 - 2.0 * u) * v * v
        return f

    def nominal_joint_force(q, qd):
        f = np.zeros(n)
        for name, (k, b, rest, pre) in springs.items():
            i = idx[name]
            f[i] = k * (q[i] - rest) + b * qd[i] + pre
        for name, b in visc.items():
            f[idx[name]] += b * qd[idx[name]]
        for name, (fc0, eps0) in coul0.items():
            f[idx[name]] += fc0 * math.tanh(qd[idx[name]] / eps0)
        return f

    def controller(t, q, qd):
        qr, qdr = ref(t)
        g = pin.computeGeneralizedGravity(nominal, nd, q)
        tau = np.zeros(n)
        for j in actuated:
            i = idx[j]
            tau[i] = g[i] + kp[j] * (qr[i] - q[i]) + kd[j] * (qdr[i] - qd[i])
            if j in relief:  # the relief valves limit what the cylinder delivers
                lo, hi, ov = relief[j]
                if tau[i] > hi:
                    relief_n[0] += 1
                    tau[i] = hi + ov * (tau[i] - hi)
                elif tau[i] < lo:
                    relief_n[0] += 1
                    tau[i] = lo + ov * (tau[i] - lo)
        return tau
    relief_n = [0]

    # backlash: the actuator torque drives a drive-side inertia JM; the joint
    # feels a stiff spring-damper through a dead band of width GAP (drive
    # angle and rate carried as extra states, one pair per such joint)
    bl = [(idx[j], g) for j, g in backlash.items()]
    JM, KB, CB = 500.0, 2e8, 2e5

    fl = [(idx[j], K, C, J) for j, (K, C, J, _) in flex.items()]
    fl_drive = [k for k, (j, v) in enumerate(flex.items()) if v[3] == "drive"]

    nb = 2 * nt + 2 * len(bl)  # start of the flex states
    nf = nb + 2 * len(fl)      # start of the low-pass states

    def sensed(x):  # what the angle sensors and the controller read
        q, qd = x[:n].copy(), x[nt:nt + n].copy()
        for k in fl_drive:
            i = fl[k][0]
            q[i], qd[i] = x[nb + 2 * k], x[nb + 2 * k + 1]
        return q, qd
    # first-order lags of the torque channels: (index, T) per lagged channel
    lp = []
    for j, i in zip(actuated, act):
        T_j = lag_ch.get(j, lp_tau)
        if T_j > 0:
            lp.append((i, T_j))
    lg = [(idx[j], prm) for j, prm in lugre.items()]
    nl = nf + len(lp)          # start of the LuGre bristle states (after the low-pass ones)

    def lugre_terms(x, k, i, prm):  # friction and z' of the k-th LuGre joint
        fc, fs, vs, s0, s1, s2 = prm
        z, v = x[nl + k], x[nt + i]
        gv = fc + (fs - fc) * math.exp(-(v / vs) ** 2)
        zd = v - s0 * abs(v) * z / gv
        return s0 * z + s1 * zd + s2 * v, zd
    bear = [(idx[j], truth.getJointId(j), mur, eps) for j, (mur, eps) in bearing.items()]
    bear_max = [0.0]
    pad = []
    for j, (mu, ltip, eps) in pads.items():
        jid = truth.getJointId(j)
        if truth.joints[jid].nv != 1 or truth.joints[jid].shortname() not in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
            sys.exit(f"padfric: {j} is not a prismatic joint")
        dtmp = truth.createData()
        pin.computeJointJacobians(truth, dtmp, pin.neutral(truth))
        Jl = pin.getJointJacobian(truth, dtmp, jid, pin.ReferenceFrame.LOCAL)[:, truth.joints[jid].idx_v]
        axis = Jl[:3] / np.linalg.norm(Jl[:3])
        pad.append((idx[j], jid, mu, ltip, eps, axis))
    pad_log = {"max": 0.0, "sum2": 0.0, "n": 0, "minL": np.inf}

    def rhs(t, x):
        q, qd = x[:nt], x[nt:2 * nt]
        qs, qds = sensed(x)
        tau_c = controller(t, qs, qds)
        tau = np.zeros(nt)
        tau[:n] = tau_c
        tau = tau - joint_force(q, qd, tau_c, t)
        extra = []
        for k, (i, gap) in enumerate(bl):
            m, md = x[2 * nt + 2 * k], x[2 * nt + 2 * k + 1]
            d = m - q[i]
            dz = d - gap / 2 if d > gap / 2 else (d + gap / 2 if d < -gap / 2 else 0.0)
            f = KB * dz + (CB * (md - qd[i]) if dz != 0.0 else 0.0)
            extra += [md, (tau_c[i] - f) / JM]
            tau[i] = tau[i] - tau_c[i] + f
        for k, (i, K, C, J) in enumerate(fl):
            m, md = x[nb + 2 * k], x[nb + 2 * k + 1]
            f = K * (m - q[i]) + C * (md - qd[i])
            extra += [md, (tau_c[i] - f) / J]
            tau[i] = tau[i] - tau_c[i] + f
        for k, (i, T_j) in enumerate(lp):
            extra.append((tau_c[i] - x[nf + k]) / T_j)
        for k, (i, prm) in enumerate(lg):
            flg, zd = lugre_terms(x, k, i, prm)
            extra.append(zd)
            tau[i] -= flg
        if psteps or drains:
            set_payload_steps(t)
        if bear or pad:
            qdd = pin.aba(truth, td, T_(q), T_(qd), T_(tau))
            pin.rnea(truth, td, T_(q), T_(qd), qdd)
            for (i, jid, mur, eps) in bear:
                fn = float(np.linalg.norm(td.f[jid].linear))
                fb = mur * fn * math.tanh(qd[i] / eps)
                tau[i] -= fb
                bear_max[0] = max(bear_max[0], abs(fb))
            for (i, jid, mu, ltip, eps, axis) in pad:
                fl_, ml_ = np.array(td.f[jid].linear), np.array(td.f[jid].angular)
                fperp = fl_ - float(fl_ @ axis) * axis
                mperp = ml_ - float(ml_ @ axis) * axis
                L = max(ltip - float(q[i]), 0.05)
                RB = np.cross(mperp, axis) / L
                RA = fperp - RB
                fp = mu * (float(np.linalg.norm(RA)) + float(np.linalg.norm(RB))) * math.tanh(qd[i] / eps)
                tau[i] -= fp
                pad_log["max"] = max(pad_log["max"], abs(fp))
                pad_log["sum2"] += fp * fp
                pad_log["n"] += 1
                pad_log["minL"] = min(pad_log["minL"], ltip - float(q[i]))
        qdd = O_(pin.aba(truth, td, T_(q), T_(qd), T_(tau)))
        return np.concatenate([qd, qdd, extra]), tau_c

    q0 = np.zeros(nt)
    for (iv, kf, cf) in flex_dofs:  # start at the static deflection of the hinge
        for _ in range(20):
            gq = O_(pin.computeGeneralizedGravity(truth, td, T_(q0)))
            q0[iv] = -gq[iv] / kf
        print(f"static deflection of the hinge at home: {q0[iv]:.5g} rad")
    x = np.concatenate([q0.copy(), np.zeros(nt), np.zeros(2 * len(bl)), np.zeros(2 * len(fl)),
                        np.zeros(len(lp)), np.zeros(len(lg))])
    if fl or lp:
        _, tau0 = rhs(0.0, x)
        for k, (i, K, C, J) in enumerate(fl):  # drive side starts with the static twist
            x[nb + 2 * k] = tau0[i] / K
        for k, (i, T_j) in enumerate(lp):
            x[nf + k] = tau0[i]
    rate_true = a.rate * clock
    every = int(math.ceil(1.0 / (rate_true * a.step) - 1e-9))
    h = 1.0 / (rate_true * every)  # an integer number of steps per sample
    rows = []
    steps = int(round(T / h))
    lp_pos = {i: k for k, (i, T_j) in enumerate(lp)}
    lg_rows = []  # per sample, per LuGre joint: (friction, z, qd)
    nom_arm = np.array(nominal.armature)
    for k in range(steps + 1):
        t = k * h
        if k % every == 0:
            dx, tau_c = rhs(t, x)
            meas = tau_c.copy()
            for i, kk in lp_pos.items():
                meas[i] = x[nf + kk]
            qT, qdT, qddT = x[:n].copy(), x[nt:nt + n].copy(), dx[nt:nt + n].copy()
            # the model residual a perfect sensor would show, at the truth state
            # (clock: at the stamped time scale): tau_act - nominal inverse dynamics
            res = tau_c - pin.rnea(nominal, nd, qT, qdT / clock, qddT / clock ** 2) - nominal_joint_force(qT, qdT / clock)
            if liftoff or sinks:
                _, Ft = tyre_extra(qT, qdT, t)
                tyre_min[0] = min(tyre_min[0], float(Ft.min()))
                lifted[0] += int(np.any(Ft <= 0.0))
                lifted[1] += 1
            ef = joint_force(x[:nt], x[nt:2 * nt], tau_c, t)[:n] - nominal_joint_force(x[:n], x[nt:nt + n])
            if lg:  # the LuGre friction is outside joint_force (it has a state)
                lgr = []
                for kk, (i, prm) in enumerate(lg):
                    flg, _ = lugre_terms(x, kk, i, prm)
                    ef[i] += flg
                    lgr.append((flg, x[nl + kk], x[nt + i]))
                lg_rows.append(lgr)
            rows.append((t * clock, sensed(x)[0], meas,
                         ef,
                         qT, res, x[n:nt].copy(), tau_c.copy(), qdT, qddT, x[:nt].copy(), x[nt:2 * nt].copy()))  # true positions (gainslope_tau)
        k1, _ = rhs(t, x)
        k2, _ = rhs(t + h / 2, x + h / 2 * k1)
        k3, _ = rhs(t + h / 2, x + h / 2 * k2)
        k4, _ = rhs(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            sys.exit(f"diverged at t = {t}")
    ts = np.array([r[0] for r in rows])
    if clock != 1.0:
        ts = np.arange(len(rows)) / a.rate  # the stamps the logger writes
    Q = np.array([r[1] for r in rows])
    Qsens = Q.copy()  # before the recording effects on the angle channels
    for j, (ee, en, eph) in ecc.items():
        Q[:, idx[j]] = Q[:, idx[j]] + ee * np.sin(en * Qsens[:, idx[j]] + eph)
    for j, gap in playq.items():
        c = Q[:, idx[j]].copy()
        y = c[0]
        for r_ in range(len(c)):
            y = min(max(y, c[r_] - gap / 2), c[r_] + gap / 2)
            c[r_] = y
        Q[:, idx[j]] = c
    mc_log = {}
    mc_series = {}  # joint -> the reading's error from lost counts
    if miscount:  # incremental encoders losing counts (own generator)
        mr = np.random.default_rng(a.seed + 27644437)
        for j, (lsb, mrate, nmax) in miscount.items():
            c = Q[:, idx[j]].copy()
            acc_, nev, lost = 0.0, 0, 0
            out = c.copy()
            for r_ in range(1, len(c)):
                dq_ = c[r_] - c[r_ - 1]
                k_ = int(mr.poisson(mrate * abs(dq_)))
                for _ in range(k_):
                    nl = int(mr.integers(1, nmax + 1))
                    acc_ -= math.copysign(nl * lsb, dq_)
                    nev += 1
                    lost += nl
                out[r_] = c[r_] + acc_
            Q[:, idx[j]] = out
            mc_log[j] = (nev, lost, acc_, float(np.sum(np.abs(np.diff(c)))))
            mc_series[j] = out - c
    if qdelay > 0:
        for i in range(n):
            Q[:, i] = np.interp(ts - qdelay, ts, Q[:, i])
    for j, dq in delay_q_ch.items():
        Q[:, idx[j]] = np.interp(ts - dq, ts, Q[:, idx[j]])
    for j, sc in q_scale.items():
        Q[:, idx[j]] *= sc
    Q = Q + q_offset
    for j, (dd, dtau) in drift_q.items():  # thermal drift of the angle sensor
        Q[:, idx[j]] += dd * (1.0 - np.exp(-ts / dtau))
    TAU = np.array([r[2] for r in rows])
    TAU_act = np.array([r[7] for r in rows])  # actuator torques (no sensor effect)
    if xtalk:
        TAU0 = TAU.copy()
        for (jt, jf, cx) in xtalk:
            TAU[:, idx[jt]] += cx * TAU0[:, idx[jf]]
    NPI = 24
    for j, hh in hyst.items():  # Prandtl-Ishlinskii: mean of plays of half-widths in (0, H)
        rr = hh * (np.arange(NPI) + 0.5) / NPI
        c = TAU[:, idx[j]].copy()
        y = np.full(NPI, c[0])
        for r_ in range(len(c)):
            y = np.minimum(np.maximum(y, c[r_] - rr), c[r_] + rr)
            c[r_] = float(y.mean())
        print(f"hyst_tau {j}: rms of the hysteresis error {math.sqrt(float(np.mean((c - TAU[:, idx[j]]) ** 2))):.4g}, max {float(np.max(np.abs(c - TAU[:, idx[j]]))):.4g}")
        TAU[:, idx[j]] = c
    for j, (kk_, ss_) in softsat.items():  # soft saturation of the transducer
        c = TAU[:, idx[j]].copy()
        ab = np.abs(c)
        y = np.where(ab <= kk_, ab, kk_ + (ss_ - kk_) * np.tanh((ab - kk_) / (ss_ - kk_)))
        newc = np.sign(c) * y
        print(f"softsat_tau {j}: {int(np.sum(ab > kk_))} of {len(c)} samples beyond the knee; rms error "
              f"{math.sqrt(float(np.mean((newc - c) ** 2))):.4g}, max {float(np.max(np.abs(newc - c))):.4g}")
        TAU[:, idx[j]] = newc
    if delay > 0:
        for i in act:
            TAU[:, i] = np.interp(ts - delay, ts, TAU[:, i])
    for j, dtc in delay_tau_ch.items():
        TAU[:, idx[j]] = np.interp(ts - dtc, ts, TAU[:, idx[j]])
    for j, s in tau_scale.items():
        TAU[:, idx[j]] *= s
    QT = np.array([r[4] for r in rows])  # true joint positions of the samples
    for j, s in gain_slope.items():
        TAU[:, idx[j]] *= 1.0 + s * QT[:, idx[j]]
    for j, (b0, b1) in drift.items():
        TAU[:, idx[j]] += b0 + b1 * ts
    for j, b in tau_offset.items():
        TAU[:, idx[j]] += b
    nr = np.random.default_rng(a.seed)
    Qclean = Q.copy()
    Q = Q + nr.normal(0, a.noise_q, Q.shape)
    if holdq:  # slow sensor nodes: sample-and-hold of their own noisy samples
        hr = np.random.default_rng(a.seed + 15485863)
        for j, (rn, hph, lat) in holdq.items():
            i = idx[j]
            # node sample m at hph + (m - 1) / rn (m = 0: before the record,
            # the machine at rest); the newest one that has arrived by t
            m = np.maximum(np.floor((ts - lat - hph) * rn).astype(int) + 1, 0)
            sm = hph + (np.arange(m.max() + 1) - 1) / rn
            vals = np.interp(sm, ts, Qclean[:, i]) + hr.normal(0, a.noise_q, len(sm))
            Q[:, i] = vals[m]
            print(f"hold_q {j}: {len(np.unique(m))} node samples over {len(ts)} rows; rms error (noise-free) "
                  f"{math.sqrt(float(np.mean((np.interp(sm, ts, Qclean[:, i])[m] - Qclean[:, i]) ** 2))):.4g}")
    tau_sigma = {}
    for i in act:
        rms = math.sqrt(float(np.mean(TAU[:, i] ** 2)))
        tau_sigma[names[i]] = a.noise_tau * rms
        TAU[:, i] += nr.normal(0, a.noise_tau * rms, len(ts))
    if spikes:
        sr = np.random.default_rng(a.seed + 104729)
        for j, (srate, samp) in spikes.items():
            i = idx[j]
            ns = sr.poisson(srate * ts[-1])
            pos = sr.integers(1, len(ts) - 3, ns)
            for s0 in pos:
                ln = int(sr.integers(1, 3))
                TAU[s0:s0 + ln, i] += (1.0 if sr.random() < 0.5 else -1.0) * samp * sr.uniform(0.5, 1.0)
            print(f"spikes_tau {j}: {ns} spikes")
    for j, lsb in quant.items():
        Q[:, idx[j]] = lsb * np.round(Q[:, idx[j]] / lsb) + 0.0  # no "-0"
    nclip = {}
    for j, (lo, hi) in clip.items():
        c = TAU[:, idx[j]]
        nclip[j] = int(np.sum((c < lo) | (c > hi)))
        TAU[:, idx[j]] = np.clip(c, lo, hi)
    # rows missing / NaN bursts (own generator: the noise above is unchanged)
    keep = np.ones(len(ts), bool)
    nanmask = np.zeros(Q.shape, bool)
    if droprows > 0 or nanq:
        gr = np.random.default_rng(a.seed + 7919)
        if droprows > 0:
            drop = gr.random(len(ts)) < droprows
            drop[0] = drop[-1] = False
            keep &= ~drop
        for (js, brate, maxlen) in nanq:
            nb_ = gr.poisson(brate * ts[-1])
            starts = np.sort(gr.integers(1, len(ts) - maxlen - 1, nb_))
            for s0 in starts:
                ln = int(gr.integers(1, maxlen + 1))
                for j in js:
                    nanmask[s0:s0 + ln, idx[j]] = True
    with open(a.out, "w") as f:
        header = a.header or f"# recorded by Pinocchio {pin.__version__} (benches/independent/record.py), effects: {a.effect}"
        f.write(header.rstrip("\n") + "\n")
        f.write(",".join(["t"] + [f"q.{c}" for c in names] + [f"tau.{c}" for c in actuated]) + "\n")
        for r in range(len(ts)):
            if not keep[r]:
                continue
            qs_ = ["NaN" if nanmask[r, i] else f"{Q[r, i]:.9g}" for i in range(n)]
            f.write(",".join([f"{ts[r]:.6f}"] + qs_ + [f"{TAU[r, i]:.9g}" for i in act]) + "\n")
    rmsq = np.sqrt(np.mean((Q - Q.mean(0)) ** 2, 0))
    print(f"wrote {a.out}: {int(keep.sum())} rows, {a.duration} s at {a.rate} Hz (true duration {T:.6g} s)")
    print("q std:", {c: float(f"{v:.3g}") for c, v in zip(names, rmsq)})
    print("q range:", {c: (float(f"{Q[:, i].min():.3g}"), float(f"{Q[:, i].max():.3g}")) for i, c in enumerate(names)})
    print("tau rms:", {c: float(f"{math.sqrt(float(np.mean(TAU[:, idx[c]] ** 2))):.4g}") for c in actuated})
    print("tau std:", {c: float(f"{float(np.std(TAU[:, idx[c]])):.4g}") for c in actuated})
    print("tau range:", {c: (float(f"{TAU[:, idx[c]].min():.4g}"), float(f"{TAU[:, idx[c]].max():.4g}")) for c in actuated})
    print("per-sample torque noise sigma:", {c: float(f"{v:.4g}") for c, v in tau_sigma.items()})
    V = np.gradient(Q, ts, axis=0)
    EF = np.array([r[3] for r in rows])
    print("rms of the joint-force change (truth - nominal springs/dampers/friction):",
          {c: float(f"{v:.4g}") for c, v in zip(names, np.sqrt(np.mean(EF ** 2, 0))) if v > 0})
    RES = np.array([r[5] for r in rows])
    print("rms of the model residual at the true state (tau_act - nominal ID; machine effects and clock):",
          {c: float(f"{v:.4g}") for c, v in zip(names, np.sqrt(np.mean(RES ** 2, 0)))})
    print("  same, its mean removed:",
          {c: float(f"{v:.4g}") for c, v in zip(names, np.std(RES, 0))})
    QS = Qsens + q_offset
    if qdelay > 0 or delay_q_ch or q_scale or quant:
        print("rms of the angle-channel error (recorded without noise - sensed):",
              {c: float(f"{v:.4g}") for c, v in zip(names, np.sqrt(np.mean((Q - QS - 0) ** 2, 0)))},
              "(noise included: per-sample noise", a.noise_q, ")")
    print("rms of the torque-channel recording error, noise included (written - actuator):",
          {c: float(f"{math.sqrt(float(np.mean((TAU[:, idx[c]] - TAU_act[:, idx[c]]) ** 2))):.4g}") for c in actuated})
    if qdelay > 0 or delay_q_ch or q_scale or np.any(q_offset != 0) or drift_q or miscount:
        # the angle-channel effects alone, noise-free, through the nominal
        # inverse dynamics (delays applied to q, qd, qdd alike; scales and
        # offsets to q, scales to the rates)
        QA = np.array([r[4] for r in rows]); QDA = np.array([r[8] for r in rows]); QDDA = np.array([r[9] for r in rows])
        for arr in (QA, QDA, QDDA):
            if qdelay > 0:
                for i in range(n):
                    arr[:, i] = np.interp(ts - qdelay, ts, arr[:, i])
            for j, dq in delay_q_ch.items():
                arr[:, idx[j]] = np.interp(ts - dq, ts, arr[:, idx[j]])
            for j, sc in q_scale.items():
                arr[:, idx[j]] *= sc
        QA = QA + q_offset
        for j, (dd, dtau) in drift_q.items():  # as offsets: the rates' share left out here
            QA[:, idx[j]] += dd * (1.0 - np.exp(-ts / dtau))
        for j, e_ in mc_series.items():
            QA[:, idx[j]] += e_
        RA = np.array([TAU_act[r] - pin.rnea(nominal, nd, QA[r], QDA[r], QDDA[r]) - nominal_joint_force(QA[r], QDA[r])
                       for r in range(len(ts))])
        print("rms of the model residual from the angle-channel effects alone (noise-free):",
              {c: float(f"{v:.4g}") for c, v in zip(names, np.sqrt(np.mean(RA ** 2, 0)))})
    if ecc or playq or holdq or drift_q or miscount:
        # the tenth round's angle effects through the nominal inverse dynamics,
        # noise-free, with numerical derivatives (the same with the sensed
        # angles gives the floor of the differentiation)
        def num_res(QQ):
            QD = np.gradient(QQ, ts, axis=0)
            QDD = np.gradient(QD, ts, axis=0)
            return np.array([TAU_act[r] - pin.rnea(nominal, nd, QQ[r], QD[r], QDD[r]) - nominal_joint_force(QQ[r], QD[r])
                             for r in range(len(ts))])
        QH = Qclean.copy()  # holds drift_q and miscount_q already (not so the sensed angles)
        for j, (rn, hph, lat) in holdq.items():
            i = idx[j]
            m = np.maximum(np.floor((ts - lat - hph) * rn).astype(int) + 1, 0)
            sm = hph + (np.arange(m.max() + 1) - 1) / rn
            QH[:, i] = np.interp(sm, ts, Qclean[:, i])[m]
        R1, R0 = num_res(QH), num_res(Qsens + q_offset)
        sl = slice(2, len(ts) - 2)
        print("rms of the model residual with the angle channels' effects (noise-free, numerical derivatives):",
              {c: float(f"{v:.4g}") for c, v in zip(names, np.sqrt(np.mean(R1[sl] ** 2, 0)))})
        print("  same with the sensed angles (differentiation floor):",
              {c: float(f"{v:.4g}") for c, v in zip(names, np.sqrt(np.mean(R0[sl] ** 2, 0)))})
        print("  median |.| with the effects:", {c: float(f"{v:.4g}") for c, v in zip(names, np.median(np.abs(R1[sl]), 0))})
    if clip:
        print("clipped samples:", nclip, "of", len(ts))
    for j, (nev, lost, acc_, trav) in mc_log.items():
        print(f"miscount_q {j}: {nev} loss events, {lost} counts lost over {trav:.4g} travelled; final error {acc_:.5g}")
    for j, (dd, dtau) in drift_q.items():
        print(f"drift_q {j}: error at the end {dd * (1.0 - math.exp(-ts[-1] / dtau)):.5g}, mean {float(np.mean(dd * (1.0 - np.exp(-ts / dtau)))):.5g}")
    if pad:
        print(f"padfric: largest pad friction {pad_log['max']:.4g}, rms over the rhs calls {math.sqrt(pad_log['sum2'] / max(pad_log['n'], 1)):.4g}, smallest overlap {pad_log['minL']:.4g}")
    if drains:
        for (jid, dm, c, t0, t1) in drains:
            print(f"drain on joint {truth.names[jid]}: {dm:g} kg at {list(c)}, {t0:g} .. {t1:g} s (share at the end {drain_frac(ts[-1] / clock, t0, t1):.4g})")
    if wind_j:
        WS = np.array([wind_vel(r[0] / clock) for r in rows])
        sp = np.linalg.norm(WS, axis=1)
        FW = np.array([[float(np.linalg.norm(F)) for F in wind_force(r[10], r[11], r[0] / clock)[1]] for r in rows])
        print("wind drag |F| per windarea (N): mean", [float(f"{v:.4g}") for v in FW.mean(0)], "max", [float(f"{v:.4g}") for v in FW.max(0)])
        print(f"wind speed: mean {sp.mean():.4g}, std {sp.std():.4g}, min {sp.min():.4g}, max {sp.max():.4g} m/s")
    if lg:
        LG = np.array(lg_rows)  # samples x joints x (F, z, qd)
        for kk, (i, (fc, fs, vs, s0, s1, s2)) in enumerate(lg):
            Fl, Zl, Vl = LG[:, kk, 0], LG[:, kk, 1], LG[:, kk, 2]
            stat = np.tanh(Vl / 1e-3) * (fc + (fs - fc) * np.exp(-(Vl / vs) ** 2))  # static (stribeck kind) friction
            print(f"lugre {names[i]}: friction rms {math.sqrt(float(np.mean(Fl ** 2))):.4g}, max |.| {float(np.max(np.abs(Fl))):.4g}; "
                  f"bristle z in ({float(Zl.min()):.4g}, {float(Zl.max()):.4g}) (FC/S0 = {fc / s0:.4g}); "
                  f"rms of (friction - static g(v) tanh(v/1e-3)) {math.sqrt(float(np.mean((Fl - stat) ** 2))):.4g}; "
                  f"samples with |qd| < VS: {int(np.sum(np.abs(Vl) < vs))} of {len(Vl)}, |qd| < 0.1 VS: {int(np.sum(np.abs(Vl) < 0.1 * vs))}")
    if ground_j:
        GF = [ground_force(r[10], r[11]) for r in rows]
        for kk, (jid, c, zg, K, D, mu, vt) in enumerate(ground_j):
            Fn = np.array([g_[1][kk][2] for g_ in GF])
            Ft = np.array([float(np.linalg.norm(g_[1][kk][:2])) for g_ in GF])
            pen = np.array([g_[2][kk] for g_ in GF])
            inc = Fn > 0.0
            print(f"ground {truth.names[jid]} at {[float(v) for v in c]}, surface z = {zg:g}: in contact in {int(inc.sum())} of {len(Fn)} samples "
                  f"({int(np.sum(np.diff(inc.astype(int)) == 1))} touch-downs); normal force max {float(Fn.max()):.4g}, "
                  f"rms {math.sqrt(float(np.mean(Fn ** 2))):.4g} (mean over the contact {float(Fn[inc].mean()) if inc.any() else 0.0:.4g}); "
                  f"friction max {float(Ft.max()):.4g}; largest penetration {float(pen.max()):.4g} m; "
                  f"point height (zg - pen) min {float(zg - pen.max()):.4g}, max {float(zg - pen.min()):.4g} m")
    if bear:
        print("largest bearing friction torque met:", float(f"{bear_max[0]:.4g}"))
    if liftoff or sinks:
        print("smallest tyre force:", float(f"{tyre_min[0]:.4g}"), "N; samples with a tyre off the ground:",
              lifted[0], "of", lifted[1])
    if hang_dofs:
        HQ = np.array([r[6] for r in rows])
        print("hanging angles (rad) max |.|:", [float(f"{v:.3g}") for v in np.abs(HQ).max(0)], "rms:",
              [float(f"{v:.3g}") for v in np.sqrt(np.mean(HQ ** 2, 0))])
        # the sling's angle from the vertical (truth kinematics; last hanging load)
        dk = truth.createData()
        jl = truth.njoints - 1
        gdir = truth.gravity.linear / np.linalg.norm(truth.gravity.linear)
        ang = []
        for r in rows:
            pin.forwardKinematics(truth, dk, r[10])
            sl = dk.oMi[jl].rotation @ (hang[-1][3] * (truth.inertias[jl].lever / np.linalg.norm(truth.inertias[jl].lever)))
            ang.append(math.acos(max(-1.0, min(1.0, float(sl @ gdir) / hang[-1][3]))))
        ang = np.array(ang)
        print("sling angle from the vertical (rad): max", float(f"{ang.max():.3g}"), "rms", float(f"{math.sqrt(float(np.mean(ang ** 2))):.3g}"))
    if droprows > 0 or nanq:
        print("rows dropped:", int((~keep).sum()), "; NaN cells:", int(nanmask[keep].sum()))
    if relief:
        print("relief valves open in", relief_n[0], "controller calls of", 4 * steps + len(rows))
    if flex_dofs:
        FQ = np.array([r[6] for r in rows])
        import os
        if os.environ.get("REC_DUMP"):
            np.savetxt(os.environ["REC_DUMP"], np.column_stack([ts, FQ, np.array([r[5] for r in rows])]))
        print("hinge angle (rad): min", float(f"{FQ.min():.4g}"), "max", float(f"{FQ.max():.4g}"), "std", float(f"{FQ.std():.3g}"))
    print("qd rms:", {c: float(f"{v:.3g}") for c, v in zip(names, np.sqrt(np.mean(V ** 2, 0)))})


if __name__ == "__main__":
    main()
