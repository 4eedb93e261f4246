//! # featherlift-cell
//!
//! Everything between the wire and the web: the two driver traits ([`driver::RobotLink`] and
//! [`driver::WrenchSensor`]), their implementations (the KUKA RSI and ATI Net F/T drivers, and the
//! simulated cell), and the cell thread that runs the controller loop clocked by the robot.
//!
//! The cell thread cannot tell simulation from hardware: it only ever sees the two traits.

pub mod control;
pub mod driver;
pub mod drivers;
pub mod sim;
