//! `--device auto|cpu|cuda`: auto takes CUDA when libtorch sees it; an explicit `cuda`
//! without CUDA is an error, never a silent fall-back to the CPU.

use std::str::FromStr;

use tch::Device;

use crate::error::BaselineError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceChoice {
    #[default]
    Auto,
    Cpu,
    Cuda,
}

impl FromStr for DeviceChoice {
    type Err = BaselineError;
    fn from_str(s: &str) -> Result<DeviceChoice, BaselineError> {
        match s {
            "auto" => Ok(DeviceChoice::Auto),
            "cpu" => Ok(DeviceChoice::Cpu),
            "cuda" => Ok(DeviceChoice::Cuda),
            _ => Err(BaselineError::UnknownDevice(s.to_owned())),
        }
    }
}

impl DeviceChoice {
    /// The libtorch device, given whether CUDA is available.
    pub fn resolve_with(self, cuda_available: bool) -> Result<Device, BaselineError> {
        match (self, cuda_available) {
            (DeviceChoice::Cpu, _) | (DeviceChoice::Auto, false) => Ok(Device::Cpu),
            (DeviceChoice::Auto | DeviceChoice::Cuda, true) => Ok(Device::Cuda(0)),
            (DeviceChoice::Cuda, false) => Err(BaselineError::CudaUnavailable),
        }
    }

    /// The libtorch device on this machine.
    pub fn resolve(self) -> Result<Device, BaselineError> {
        self.resolve_with(tch::Cuda::is_available())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuda_without_cuda_is_an_error_and_auto_falls_to_cpu() {
        assert!(matches!(
            DeviceChoice::Cuda.resolve_with(false),
            Err(BaselineError::CudaUnavailable)
        ));
        assert_eq!(DeviceChoice::Auto.resolve_with(false).unwrap(), Device::Cpu);
        assert_eq!(
            DeviceChoice::Auto.resolve_with(true).unwrap(),
            Device::Cuda(0)
        );
        assert_eq!("cpu".parse::<DeviceChoice>().unwrap(), DeviceChoice::Cpu);
        assert!("gpu".parse::<DeviceChoice>().is_err());
        // On this machine: the real probe agrees with the rule.
        let real = DeviceChoice::Cuda.resolve();
        assert_eq!(real.is_ok(), tch::Cuda::is_available());
    }
}
