//! sgm
