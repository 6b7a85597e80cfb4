use serde::{Deserialize, Serialize};

use super::LeakOff;
use crate::registry::Kind;

/// Carter leak-off: v_l = c_L / sqrt(t - t_exposure) for t > t_exposure, else 0.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Carter {
    /// c_L: Carter leak-off coefficient [m/s^0.5].
    #[serde(default = "default_cl")]
    pub coefficient: f64,
}

fn default_cl() -> f64 {
    1e-5
}

impl Default for Carter {
    fn default() -> Self {
        Self {
            coefficient: default_cl(),
        }
    }
}

#[typetag::serde(name = "carter")]
impl LeakOff for Carter {
    fn velocity(&self, t: f64, exposure: &[f64], out: &mut [f64]) {
        for (o, &te) in out.iter_mut().zip(exposure) {
            *o = if t > te {
                self.coefficient / (t - te).sqrt()
            } else {
                0.0
            };
        }
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::non_negative("coefficient", self.coefficient)
    }
}

crate::register_closure!(
    Kind::Leakoff,
    dyn LeakOff,
    Carter,
    "carter",
    "v_l = c_L / sqrt(t - t_exposure) (Carter)",
    [("coefficient", "c_L: Carter coefficient [m/s^0.5]")]
);
