//! Contact between the pantograph head and the contact wire: the force y the catenary spring
//! transmits for a head displacement x1 into it.

use serde::{Deserialize, Serialize};

/// `bilateral` (the paper): y = k·x1, negative when the spring pulls the head down, as if the
/// head were fixed to the wire. `unilateral`: y = max(0, k·x1), the head leaves the wire instead
/// of pulling it; y = 0 is then a loss of contact in the sense of EN 50317 / EN 50318.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Contact {
    #[default]
    Bilateral,
    Unilateral,
}

impl Contact {
    /// Contact force y, N, for stiffness k (N/m) and head displacement x1 (m). A NaN stays NaN,
    /// so a diverging state is still caught downstream.
    #[inline]
    pub fn force(self, k: f64, x1: f64) -> f64 {
        let spring = k * x1;
        match self {
            Contact::Bilateral => spring,
            Contact::Unilateral if spring < 0.0 => 0.0,
            Contact::Unilateral => spring,
        }
    }

    /// Whether the head touches the wire: always for bilateral contact, y > 0 for unilateral.
    #[inline]
    pub fn in_contact(self, k: f64, x1: f64) -> bool {
        match self {
            Contact::Bilateral => true,
            Contact::Unilateral => k * x1 > 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilateral_force_is_the_linear_spring() {
        assert_eq!(Contact::Bilateral.force(3600.0, 0.01), 36.0);
        assert_eq!(Contact::Bilateral.force(3600.0, -0.01), -36.0);
        assert!(Contact::Bilateral.in_contact(3600.0, -0.01));
    }

    #[test]
    fn unilateral_force_never_pulls() {
        assert_eq!(Contact::Unilateral.force(3600.0, 0.01), 36.0);
        assert_eq!(Contact::Unilateral.force(3600.0, -0.01), 0.0);
        assert_eq!(Contact::Unilateral.force(3600.0, 0.0), 0.0);
        assert!(Contact::Unilateral.force(3600.0, f64::NAN).is_nan());
        assert!(!Contact::Unilateral.in_contact(3600.0, -0.01));
        assert!(!Contact::Unilateral.in_contact(3600.0, 0.0));
        assert!(Contact::Unilateral.in_contact(3600.0, 1e-6));
    }

    #[test]
    fn names_are_the_scenario_words() {
        #[derive(Deserialize)]
        struct Wrapper {
            contact: Contact,
        }
        let parsed: Result<Wrapper, _> = toml::from_str("contact = \"unilateral\"");
        assert_eq!(parsed.map(|w| w.contact).ok(), Some(Contact::Unilateral));
        assert!(toml::from_str::<Wrapper>("contact = \"sticky\"").is_err());
        assert_eq!(Contact::default(), Contact::Bilateral);
    }
}
