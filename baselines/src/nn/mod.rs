//! Network pieces shared by the baselines: the vision stack ([`encoder`]), the differentiable
//! DMP ([`dmp`]) and small layer helpers ([`layers`]).

pub mod dmp;
pub mod encoder;
pub mod layers;
