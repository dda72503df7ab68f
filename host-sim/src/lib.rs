//! Host side of the simulator: everything that needs `std`.
pub mod demo;
pub mod image_io;
pub mod params;
pub mod robot_config;
pub mod sim;
pub mod wcet;
