//! Newton–Euler leg dynamics against independent physics: statics by hand, the Jacobian
//! transpose, rigid rotation, and the Lagrangian equations of motion built from numerically
//! differentiated kinetic and potential energy.

// Joint-indexed loops read like the equations they check.
#![allow(clippy::needless_range_loop)]

use hexapod_kinematics::nalgebra::{Matrix3, Point3, Vector3};
use hexapod_kinematics::{FrameMotion, GRAVITY, LegId, LegModel, LegMotion, Robot};
use proptest::prelude::*;

const G: Vector3<f64> = Vector3::new(0.0, 0.0, -GRAVITY);

fn robot() -> Robot {
    Robot::seed()
}

fn zero_motion() -> FrameMotion {
    FrameMotion {
        omega: Vector3::zeros(),
        omega_dot: Vector3::zeros(),
        accel: Vector3::zeros(),
    }
}

/// Per link: centre of mass, joint origin, joint axis.
type Geometry = [[Vector3<f64>; 3]; 3];

/// Centre of mass of each link, joint origins and joint axes, in {0}, from forward kinematics.
fn geometry(leg: &LegModel, q: &[f64; 3]) -> Geometry {
    let fr = leg.frames(q);
    let com = std::array::from_fn(|k| (fr.links[k] * Point3::from(leg.links[k].mass.com)).coords);
    let origin = std::array::from_fn(|k| fr.links[k].translation.vector);
    let axis = std::array::from_fn(|k| fr.links[k].rotation.matrix().column(2).into_owned());
    [com, origin, axis]
}

#[test]
fn static_gravity_torques_equal_the_sum_of_r_cross_mg() {
    let r = robot();
    for l in LegId::ALL {
        let leg = r.leg(l);
        for q in [[0.0, 0.0, 0.0], [0.4, -0.3, 0.8], [-1.0, 0.9, -0.6]] {
            let nd = leg.newton_euler(
                &LegMotion {
                    q,
                    ..Default::default()
                },
                &FrameMotion::upright_at_rest(),
                &Vector3::zeros(),
            );
            let [com, origin, axis] = geometry(leg, &q);
            for j in 0..3 {
                // The servo holds the leg against gravity: τ = −ẑⱼ · Σ_{k ≥ j} (c_k − o_j) × m_k g.
                let hand: f64 = -(j..3)
                    .map(|k| {
                        axis[j].dot(&(com[k] - origin[j]).cross(&(G * leg.links[k].mass.mass)))
                    })
                    .sum::<f64>();
                assert!(
                    (nd.torques[j] - hand).abs() < 1e-12,
                    "{l} q {q:?} joint {j}: {} vs {hand}",
                    nd.torques[j]
                );
            }
            // The mount carries the leg's weight: the leg pushes the body down by m g.
            let m: f64 = leg.links.iter().map(|k| k.mass.mass).sum();
            assert!((nd.force_on_base - G * m).norm() < 1e-12);
        }
    }
}

fn foot_jacobian(leg: &LegModel, q: &[f64; 3]) -> Matrix3<f64> {
    let h = 1e-6;
    let mut j = Matrix3::zeros();
    for i in 0..3 {
        let (mut qp, mut qm) = (*q, *q);
        qp[i] += h;
        qm[i] -= h;
        j.set_column(
            i,
            &((leg.foot_in_leg(&qp) - leg.foot_in_leg(&qm)) / (2.0 * h)),
        );
    }
    j
}

/// Kinetic energy of the leg on a fixed base with every link's velocity by numeric
/// differentiation of forward kinematics along q + t q̇.
fn kinetic_energy(leg: &LegModel, q: &[f64; 3], qd: &[f64; 3]) -> f64 {
    let h = 1e-5;
    let at = |t: f64| {
        let qt = std::array::from_fn(|i| q[i] + t * qd[i]);
        leg.frames(&qt)
    };
    let (fp, fm, f0) = (at(h), at(-h), at(0.0));
    let mut t = 0.0;
    for k in 0..3 {
        let mp = &leg.links[k].mass;
        let c = |f: &hexapod_kinematics::LegFrames| (f.links[k] * Point3::from(mp.com)).coords;
        let v = (c(&fp) - c(&fm)) / (2.0 * h);
        let r0 = f0.links[k].rotation.matrix();
        let rdot = (fp.links[k].rotation.matrix() - fm.links[k].rotation.matrix()) / (2.0 * h);
        let w = rdot * r0.transpose();
        let omega = Vector3::new(
            w[(2, 1)] - w[(1, 2)],
            w[(0, 2)] - w[(2, 0)],
            w[(1, 0)] - w[(0, 1)],
        ) / 2.0;
        let inertia_world = r0 * mp.inertia * r0.transpose();
        t += 0.5 * mp.mass * v.norm_squared() + 0.5 * omega.dot(&(inertia_world * omega));
    }
    t
}

/// Mass matrix from the kinetic energy: T is a quadratic form in q̇.
fn mass_matrix(leg: &LegModel, q: &[f64; 3]) -> Matrix3<f64> {
    let e = |i: usize| {
        let mut v = [0.0; 3];
        v[i] = 1.0;
        v
    };
    let mut m = Matrix3::zeros();
    for i in 0..3 {
        m[(i, i)] = 2.0 * kinetic_energy(leg, q, &e(i));
        for j in 0..i {
            let mut ij = e(i);
            ij[j] = 1.0;
            let v = kinetic_energy(leg, q, &ij)
                - kinetic_energy(leg, q, &e(i))
                - kinetic_energy(leg, q, &e(j));
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
    m
}

fn potential_energy(leg: &LegModel, q: &[f64; 3]) -> f64 {
    let [com, _, _] = geometry(leg, q);
    (0..3)
        .map(|k| leg.links[k].mass.mass * GRAVITY * com[k].z)
        .sum()
}

/// τ = M q̈ + Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q + ∂V/∂q  (Euler–Lagrange).
fn lagrangian_torques(leg: &LegModel, q: &[f64; 3], qd: &[f64; 3], qdd: &[f64; 3]) -> Vector3<f64> {
    let h = 1e-4;
    let m = mass_matrix(leg, q);
    let qdv = Vector3::from(*qd);
    let mut dm = [Matrix3::zeros(); 3];
    let mut dv = Vector3::zeros();
    for k in 0..3 {
        let (mut qp, mut qm) = (*q, *q);
        qp[k] += h;
        qm[k] -= h;
        dm[k] = (mass_matrix(leg, &qp) - mass_matrix(leg, &qm)) / (2.0 * h);
        let hv = 1e-6;
        let (mut vp, mut vm) = (*q, *q);
        vp[k] += hv;
        vm[k] -= hv;
        dv[k] = (potential_energy(leg, &vp) - potential_energy(leg, &vm)) / (2.0 * hv);
    }
    let mdot: Matrix3<f64> = (0..3).map(|k| dm[k] * qd[k]).sum();
    let quad = Vector3::from_fn(|i, _| 0.5 * qdv.dot(&(dm[i] * qdv)));
    m * Vector3::from(*qdd) + mdot * qdv - quad + dv
}

#[test]
fn rigidly_rotating_base_needs_the_centripetal_force() {
    // Leg locked (q̇ = q̈ = 0) on a base spinning at constant ω, no gravity: the base must supply
    // Σ m a_c with a_c = ω × (ω × c), and the torque d/dt of the angular momentum about {0}.
    let r = robot();
    let leg = r.leg(LegId::L3);
    let q = [0.3, -0.4, 0.5];
    let omega = Vector3::new(0.7, -1.1, 2.3);
    let base = FrameMotion {
        omega,
        ..zero_motion()
    };
    let nd = leg.newton_euler(
        &LegMotion {
            q,
            ..Default::default()
        },
        &base,
        &Vector3::zeros(),
    );
    let [com, _, _] = geometry(leg, &q);
    let fr = leg.frames(&q);
    let mut force = Vector3::zeros();
    let mut torque = Vector3::zeros();
    for k in 0..3 {
        let mp = &leg.links[k].mass;
        let a = omega.cross(&omega.cross(&com[k]));
        force += a * mp.mass;
        let rk = fr.links[k].rotation.matrix();
        let iw = rk * mp.inertia * rk.transpose();
        torque += com[k].cross(&(a * mp.mass)) + omega.cross(&(iw * omega));
    }
    assert!((nd.force_on_base + force).norm() < 1e-12 * force.norm().max(1.0));
    assert!((nd.torque_on_base + torque).norm() < 1e-10 * torque.norm().max(1e-3));
}

#[test]
fn body_level_statics_balance_foot_force_and_weight() {
    // On the body, at rest: leg force on the body = ground force on the foot + the leg's
    // weight, and the torque about the mount balances them.
    let r = robot();
    let q = r.standing_angles().unwrap();
    for l in LegId::ALL {
        let leg = r.leg(l);
        let f = Vector3::new(0.3, -0.2, 4.5);
        let d = r.leg_dynamics(
            l,
            &LegMotion {
                q: q[l.index()],
                ..Default::default()
            },
            &FrameMotion::upright_at_rest(),
            &f,
        );
        let m: f64 = leg.links.iter().map(|k| k.mass.mass).sum();
        assert!((d.force_on_base - (f + G * m)).norm() < 1e-12);
        let mount = leg.mount.translation.vector;
        let fr = leg.frames(&q[l.index()]);
        let foot = leg.foot_in_body(&q[l.index()]) - mount;
        let mut torque = foot.cross(&f);
        for k in 0..3 {
            let c = (leg.mount * fr.links[k] * Point3::from(leg.links[k].mass.com)).coords - mount;
            torque += c.cross(&(G * leg.links[k].mass.mass));
        }
        assert!((d.torque_on_base - torque).norm() < 1e-12, "{l}");
    }
}

fn angle() -> impl Strategy<Value = f64> {
    -1.5..1.5f64
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn foot_force_at_rest_gives_jacobian_transpose(
        leg_i in 0usize..6, a in angle(), b in angle(), c in angle(),
        fx in -20.0..20.0f64, fy in -20.0..20.0f64, fz in -20.0..20.0f64,
    ) {
        let r = robot();
        let leg = r.leg(LegId::ALL[leg_i]);
        let q = [a, b, c];
        let f = Vector3::new(fx, fy, fz);
        let nd = leg.newton_euler(&LegMotion { q, ..Default::default() }, &zero_motion(), &f);
        // The servos balance the ground's force on the foot: τ = −Jᵀ F.
        let expected = -(foot_jacobian(leg, &q).transpose() * f);
        for j in 0..3 {
            prop_assert!((nd.torques[j] - expected[j]).abs() < 1e-8 * (1.0 + f.norm()),
                "joint {}: {} vs {}", j, nd.torques[j], expected[j]);
        }
    }

    #[test]
    fn torques_match_the_lagrangian(
        leg_i in 0usize..6, a in angle(), b in angle(), c in angle(),
        v in prop::array::uniform3(-6.0..6.0f64), acc in prop::array::uniform3(-200.0..200.0f64),
    ) {
        let r = robot();
        let leg = r.leg(LegId::ALL[leg_i]);
        let q = [a, b, c];
        let nd = leg.newton_euler(&LegMotion { q, qd: v, qdd: acc }, &FrameMotion::upright_at_rest(), &Vector3::zeros());
        let lag = lagrangian_torques(leg, &q, &v, &acc);
        let ne = Vector3::from(nd.torques);
        prop_assert!((ne - lag).norm() <= 1e-6 * lag.norm(), "NE {:?} vs Lagrange {:?}", ne, lag);
    }
}
