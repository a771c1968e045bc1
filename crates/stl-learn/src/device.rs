//! Picking the burn device at run time.

use burn::prelude::Device;

use crate::error::LearnError;

/// The device names this build offers, comma separated.
pub fn available_devices() -> String {
    let mut v: Vec<&str> = Vec::new();
    if cfg!(feature = "flex") {
        v.push("flex");
    }
    if cfg!(feature = "ndarray") {
        v.push("ndarray");
    }
    if cfg!(feature = "cuda") {
        v.push("cuda");
    }
    v.join(", ")
}

/// The device called `name`: `flex` (burn-flex, the default), `ndarray` (burn-ndarray) or `cuda`
/// (the first CUDA GPU), where the Cargo feature of that name is enabled. Model code does not
/// change with the device.
pub fn device(name: &str) -> Result<Device, LearnError> {
    match name {
        #[cfg(feature = "flex")]
        "flex" => Ok(Device::flex()),
        #[cfg(feature = "ndarray")]
        #[allow(deprecated)]
        "ndarray" => Ok(Device::ndarray()),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(Device::cuda(0)),
        other => Err(LearnError::Device(other.to_string(), available_devices())),
    }
}
