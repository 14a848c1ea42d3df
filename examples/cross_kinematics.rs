//! Prints the kinematics of the Maltese cross over one revolution of the
//! driver, from the model's own functions and the model description's start
//! values, as CSV on stdout: the driver angle theta (rad), the motor angle
//! phi1, the zone, engaged, beta, i3 and di3/dalpha. The documentation's
//! kinematics figure is drawn from it (scripts/documentation/make_figures.py).
//!
//! `cargo run --release --example cross_kinematics [POINTS]`

use std::f64::consts::TAU;

use shell_conveyor::model::maltese_cross::Cross;
use shell_conveyor::variables::start_params;

fn main() {
    let points: usize = std::env::args().nth(1).and_then(|n| n.parse().ok()).unwrap_or(2001);
    let (params, _dof) = start_params();
    let cross = Cross::new(&params);
    println!("theta,phi1,zone,engaged,beta,i3,di3_dalpha");
    for j in 0..points {
        let theta = params.alpha0 + TAU * j as f64 / (points - 1) as f64;
        let phi1 = (theta - params.alpha0) / params.i13;
        let zone = cross.zone_of(phi1);
        let ratio = cross.ratio(zone, phi1);
        let beta = cross.angles(zone, phi1).beta;
        let engaged = u8::from(Cross::is_engaged(zone));
        println!("{theta:.17e},{phi1:.17e},{zone},{engaged},{beta:.17e},{:.17e},{:.17e}", ratio.i3, ratio.di3);
    }
}
