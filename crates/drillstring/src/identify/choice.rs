//! The choice between the processes fitted to the same record: log-likelihood, Akaike's and
//! Schwarz's criteria, and Akaike weights.
//!
//! Both processes have four parameters and see the same samples, so their AIC and BIC differ by
//! the same amount, −2 Δln L, and always agree; both are reported because readers look for them.

use super::estimate::Fit;
use super::model::ProcessKind;

/// One process's criteria.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Criteria {
    /// Which process.
    pub process: ProcessKind,
    /// ln L at the maximum.
    pub log_likelihood: f64,
    /// −2 ln L + 2k.
    pub aic: f64,
    /// −2 ln L + k ln n.
    pub bic: f64,
    /// AIC minus the smallest AIC.
    pub delta_aic: f64,
    /// BIC minus the smallest BIC.
    pub delta_bic: f64,
    /// Akaike weight exp(−ΔAIC/2)/Σ exp(−ΔAIC/2): the relative likelihood of the process among
    /// those fitted.
    pub akaike_weight: f64,
}

/// The criteria of every fit and the preferred process.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelChoice {
    /// One entry per fit, in the order given.
    pub criteria: Vec<Criteria>,
    /// The process with the smallest AIC.
    pub preferred_aic: ProcessKind,
    /// The process with the smallest BIC.
    pub preferred_bic: ProcessKind,
}

/// The model choice among `fits` (at least one).
pub fn choose(fits: &[Fit]) -> Option<ModelChoice> {
    let best = |f: fn(&Fit) -> f64| {
        fits.iter()
            .min_by(|a, b| f(a).total_cmp(&f(b)))
            .map(|fit| (fit.process, f(fit)))
    };
    let (preferred_aic, min_aic) = best(Fit::aic)?;
    let (preferred_bic, min_bic) = best(Fit::bic)?;
    let total: f64 = fits
        .iter()
        .map(|f| (-(f.aic() - min_aic) / 2.0).exp())
        .sum();
    let criteria = fits
        .iter()
        .map(|f| Criteria {
            process: f.process,
            log_likelihood: f.log_likelihood,
            aic: f.aic(),
            bic: f.bic(),
            delta_aic: f.aic() - min_aic,
            delta_bic: f.bic() - min_bic,
            akaike_weight: (-(f.aic() - min_aic) / 2.0).exp() / total,
        })
        .collect();
    Some(ModelChoice {
        criteria,
        preferred_aic,
        preferred_bic,
    })
}

#[cfg(test)]
mod tests {
    use super::super::recovery_tests::{record, stick_slip};
    use super::*;
    use crate::identify::fit;
    use crate::process::{CoupledProcess, OrnsteinUhlenbeck, Process};

    /// On a bit speed in stick-slip the two processes differ (the coupled one freezes when the
    /// bit sticks and races when it slips): the criteria pick the one that made the record.
    #[test]
    fn the_process_that_made_the_record_is_preferred() {
        let base = stick_slip(40.0);
        let ou = OrnsteinUhlenbeck::new(1.0, 0.05).unwrap();
        let cp = CoupledProcess::new(0.01, 0.005).unwrap();
        let made: [(&dyn Process, ProcessKind); 2] =
            [(&ou, ProcessKind::Ou), (&cp, ProcessKind::Cp)];
        for (process, kind) in made {
            let obs = record(&base, process, 5);
            let fits = [fit(&obs, ProcessKind::Ou), fit(&obs, ProcessKind::Cp)];
            let c = choose(&fits).unwrap();
            assert_eq!((c.preferred_aic, c.preferred_bic), (kind, kind), "{c:?}");
            let other = c.criteria.iter().find(|k| k.process != kind).unwrap();
            assert!(
                other.delta_aic > 10.0 && other.akaike_weight < 0.01,
                "{c:?}"
            );
            assert_eq!(other.delta_aic, other.delta_bic);
        }
    }
}
