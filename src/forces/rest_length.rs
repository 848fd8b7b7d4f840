//! Rest length `s` of one spring edge, from the states of its two ends (MODEL.md, "Rest lengths").
//!
//! ```text
//! s = min(1, s_sister, s_apoptotic(a), s_apoptotic(b))
//!
//! s_sister       = eps + (1 - eps) tau / T_grow     if a and b are sisters of age tau < T_grow
//! s_apoptotic(x) = 1 - 2 tau_A   for tau_A <= 1/2   if x is an apoptotic epithelial cell, tau_A the time
//!                = 0             for tau_A >  1/2   since its apoptosis began, and the other end is
//!                                                   epithelial (to a stromal neighbour the rule is s = 1)
//! ```
//! with `T_grow = 1 h`, `eps = 0.1` (the division separation). An edge with a ghost end has `s = 1`.
//!
//! Decisions where MODEL.md is silent, both taken so that `s` stays continuous in time:
//! - **Both ends apoptotic**: the smaller of the two apoptotic rest lengths (the cell further into
//!   apoptosis decides). When the second cell starts apoptosis its own rule gives 1, so nothing jumps.
//! - **An apoptotic sister**: the smaller of the sister and the apoptotic rest lengths. Each rule is 1 at the
//!   moment it starts (apoptosis) or stops (growth), so the minimum is continuous at every breakpoint.
//!
//! Negative times are read as 0 (the state has just begun). A stromal cell has no apoptotic state in the
//! model: an `apoptosis_time` given for a stromal or ghost end is ignored.

use super::NodeKind;

/// Parameters of the rest-length rules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestLengthParams {
    /// Growth time of sisters after a division, `T_grow` (h). Default 1.
    pub t_grow: f64,
    /// Division separation `eps`: the rest length of two sisters at birth (CD). Default 0.1.
    pub division_separation: f64,
}

impl Default for RestLengthParams {
    fn default() -> Self {
        RestLengthParams {
            t_grow: 1.0,
            division_separation: 0.1,
        }
    }
}

/// What the rest-length rules need to know about one end of an edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndState {
    /// The node's kind.
    pub kind: NodeKind,
    /// Time since this cell's apoptosis began (h), `None` if it is not apoptotic.
    pub apoptosis_time: Option<f64>,
}

impl EndState {
    /// A node that is not apoptotic.
    pub fn healthy(kind: NodeKind) -> Self {
        EndState {
            kind,
            apoptosis_time: None,
        }
    }

    /// An epithelial cell `tau_a` hours into apoptosis.
    pub fn apoptotic(tau_a: f64) -> Self {
        EndState {
            kind: NodeKind::Epithelial,
            apoptosis_time: Some(tau_a),
        }
    }
}

/// The rest length of the edge between `a` and `b`; `sister_age` is `Some(tau)` when `a` and `b` are the two
/// daughters of one division and `tau` their (common) age, `None` otherwise. See the module doc for the
/// formula. The result lies in `[0, 1]`.
pub fn rest_length(
    a: EndState,
    b: EndState,
    sister_age: Option<f64>,
    params: &RestLengthParams,
) -> f64 {
    if a.kind == NodeKind::Ghost || b.kind == NodeKind::Ghost {
        return 1.0;
    }
    let mut s: f64 = 1.0;
    if let Some(tau) = sister_age {
        let tau = tau.max(0.0);
        if tau < params.t_grow {
            let eps = params.division_separation;
            s = s.min(eps + (1.0 - eps) * tau / params.t_grow);
        }
    }
    let both_epithelial = a.kind == NodeKind::Epithelial && b.kind == NodeKind::Epithelial;
    if both_epithelial {
        for end in [a, b] {
            if let Some(tau_a) = end.apoptosis_time {
                s = s.min(apoptotic_rest_length(tau_a));
            }
        }
    }
    s
}

/// `1 - 2 tau_A` for `tau_A <= 1/2`, then 0: the rest length from an apoptotic epithelial cell to an
/// epithelial neighbour.
#[inline]
pub fn apoptotic_rest_length(tau_a: f64) -> f64 {
    let tau_a = tau_a.max(0.0);
    if tau_a <= 0.5 {
        1.0 - 2.0 * tau_a
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use NodeKind::*;

    const P: RestLengthParams = RestLengthParams {
        t_grow: 1.0,
        division_separation: 0.1,
    };

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-15
    }

    #[test]
    fn default_is_one_for_every_kind_pair() {
        for ka in [Ghost, Stromal, Epithelial] {
            for kb in [Ghost, Stromal, Epithelial] {
                let s = rest_length(EndState::healthy(ka), EndState::healthy(kb), None, &P);
                assert_eq!(s, 1.0, "{ka:?}-{kb:?}");
            }
        }
    }

    #[test]
    fn sisters_grow_linearly_over_t_grow() {
        let e = EndState::healthy(Epithelial);
        assert!(close(rest_length(e, e, Some(0.0), &P), 0.1));
        assert!(close(rest_length(e, e, Some(0.5), &P), 0.1 + 0.9 * 0.5));
        assert!(close(
            rest_length(e, e, Some(1.0 - 1e-9), &P),
            0.1 + 0.9 * (1.0 - 1e-9)
        ));
        assert_eq!(rest_length(e, e, Some(1.0), &P), 1.0);
        assert_eq!(rest_length(e, e, Some(3.0), &P), 1.0);
        assert!(close(rest_length(e, e, Some(-1.0), &P), 0.1));
        // Another T_grow and eps are honoured.
        let q = RestLengthParams {
            t_grow: 2.0,
            division_separation: 0.2,
        };
        assert!(close(rest_length(e, e, Some(1.0), &q), 0.2 + 0.8 * 0.5));
    }

    #[test]
    fn apoptotic_shrinks_to_epithelial_neighbours_only() {
        let e = EndState::healthy(Epithelial);
        let st = EndState::healthy(Stromal);
        let cases = [
            (0.0, 1.0),
            (0.25, 0.5),
            (0.5, 0.0),
            (0.5 + 1e-12, 0.0),
            (0.75, 0.0),
            (1.0, 0.0),
        ];
        for (tau, want) in cases {
            let a = EndState::apoptotic(tau);
            assert!(close(rest_length(a, e, None, &P), want), "tau {tau}");
            assert!(
                close(rest_length(e, a, None, &P), want),
                "tau {tau} (swapped)"
            );
            assert_eq!(rest_length(a, st, None, &P), 1.0, "to stromal, tau {tau}");
            assert_eq!(rest_length(st, a, None, &P), 1.0, "to stromal, tau {tau}");
        }
        // Continuity just below the breakpoint.
        let s = rest_length(EndState::apoptotic(0.5 - 1e-9), e, None, &P);
        assert!(s > 0.0 && s < 3e-9);
    }

    #[test]
    fn both_apoptotic_takes_the_smaller() {
        let a = EndState::apoptotic(0.1);
        let b = EndState::apoptotic(0.3);
        assert!(close(rest_length(a, b, None, &P), 1.0 - 0.6));
        assert!(close(rest_length(b, a, None, &P), 1.0 - 0.6));
        // The second cell entering apoptosis changes nothing at that instant.
        let fresh = EndState::apoptotic(0.0);
        assert!(close(rest_length(a, fresh, None, &P), 0.8));
    }

    #[test]
    fn apoptotic_sister_takes_the_smaller() {
        let a = EndState::apoptotic(0.1); // apoptotic rule: 0.8
        let e = EndState::healthy(Epithelial);
        assert!(close(rest_length(a, e, Some(0.2), &P), 0.1 + 0.9 * 0.2)); // sister rule 0.28 < 0.8
        assert!(close(rest_length(a, e, Some(0.9), &P), 0.8)); // sister rule 0.91 > 0.8
        assert!(close(rest_length(a, e, Some(1.0), &P), 0.8)); // growth over
    }

    #[test]
    fn ghost_ends_and_stromal_apoptosis_are_ignored() {
        let g = EndState {
            kind: Ghost,
            apoptosis_time: Some(0.4),
        };
        let a = EndState::apoptotic(0.4);
        assert_eq!(rest_length(g, a, Some(0.0), &P), 1.0);
        let sa = EndState {
            kind: Stromal,
            apoptosis_time: Some(0.4),
        };
        assert_eq!(rest_length(sa, EndState::healthy(Stromal), None, &P), 1.0);
        assert_eq!(
            rest_length(sa, EndState::healthy(Epithelial), None, &P),
            1.0
        );
    }
}
