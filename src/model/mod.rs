//! The physics of the shell conveyor: Maltese-cross kinematics, the hydraulic
//! circuit with its distributor, and the 1-DOF and 2-DOF equations of motion.
//! Nothing here knows about FMI.

pub mod hydraulics;
pub mod maltese_cross;
pub mod one_dof;
pub mod params;
pub mod plant;
pub mod two_dof;

pub use params::{Dof, Params};
pub use plant::{Inputs, Mode, Outputs, Plant};
