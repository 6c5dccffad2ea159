//! The configurations of a study: the base configuration with every combination of the values
//! of its axes ([`Axis`]), in grid order (the last axis varies fastest).

use std::collections::HashMap;
use std::fmt;

use super::error::StudyError;
use crate::config::{file, ConfigError, WalkConfig};

/// Largest number of configurations of a grid.
pub const MAX_CONFIGS: usize = 10_000;

/// One swept key of the configuration and its values, as TOML values in the order given
/// (`--set key=V1,V2,...` on the command line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Axis {
    /// A dotted key of the walk configuration, e.g. `feedback.x.k3`.
    pub key: String,
    /// TOML values, e.g. `0.1` or `[0.9, 0.9, 0]`.
    pub values: Vec<String>,
}

/// `key=V1,V2,...`.
impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.key, self.values.join(","))
    }
}

/// The configurations of a study, each with its values of the axes and its hash.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The swept keys, in axis order.
    pub keys: Vec<String>,
    /// Per configuration: the values of the keys (as given) and the configuration.
    pub configs: Vec<(Vec<String>, WalkConfig)>,
    /// Per configuration: its [`file::short_hash`], part of the run ids.
    pub hashes: Vec<String>,
}

impl Grid {
    /// The grid of `base` and `axes`. Every configuration is validated and no two may be
    /// equal, so a bad value fails before any run; a value that is not a valid setting of its
    /// key is the configuration's error ([`StudyError::Sim`] with a [`ConfigError::Override`]).
    pub fn new(base: &WalkConfig, axes: &[Axis]) -> Result<Grid, StudyError> {
        let mut keys: Vec<String> = Vec::new();
        let mut configs = vec![(Vec::new(), base.clone())];
        for axis in axes {
            if keys.contains(&axis.key) {
                return Err(StudyError::DuplicateAxis {
                    axis: axis.to_string(),
                });
            }
            if axis.values.len().saturating_mul(configs.len()) > MAX_CONFIGS {
                return Err(StudyError::TooManyConfigurations {
                    axis: axis.to_string(),
                });
            }
            let mut next = Vec::with_capacity(axis.values.len() * configs.len());
            for (given, config) in &configs {
                for value in &axis.values {
                    let changed = file::apply_override(config, &axis.key, value)?;
                    changed.validate().map_err(|e| ConfigError::Override {
                        key: format!("{}={value}", axis.key),
                        reason: format!("{}: {}", e.key, e.reason),
                    })?;
                    let mut given = given.clone();
                    given.push(value.clone());
                    next.push((given, changed));
                }
            }
            keys.push(axis.key.clone());
            configs = next;
        }
        let hashes = configs
            .iter()
            .map(|(_, c)| file::short_hash(c))
            .collect::<Result<Vec<_>, _>>()?;
        let grid = Grid {
            keys,
            configs,
            hashes,
        };
        let mut first: HashMap<&str, usize> = HashMap::new();
        for (j, hash) in grid.hashes.iter().enumerate() {
            if let Some(&i) = first.get(hash.as_str()) {
                return Err(StudyError::SameConfiguration {
                    label: grid.label(j),
                    other: grid.label(i),
                });
            }
            first.insert(hash, j);
        }
        Ok(grid)
    }

    /// The number of configurations.
    pub fn len(&self) -> usize {
        self.configs.len()
    }

    /// Whether the grid has no configuration (never: it holds at least the base).
    pub fn is_empty(&self) -> bool {
        self.configs.is_empty()
    }

    /// The values of the axes of configuration `i`, as given.
    pub fn values(&self, i: usize) -> &[String] {
        &self.configs[i].0
    }

    /// Configuration `i`.
    pub fn config(&self, i: usize) -> &WalkConfig {
        &self.configs[i].1
    }

    /// `key=value` of configuration `i`, for labels (empty without axes).
    pub fn label(&self, i: usize) -> String {
        self.keys
            .iter()
            .zip(self.values(i))
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The axes this grid is the product of ([`axes_of`]).
    pub fn axes(&self) -> Vec<Axis> {
        let values: Vec<&[String]> = self.configs.iter().map(|(v, _)| v.as_slice()).collect();
        axes_of(&self.keys, &values)
    }
}

/// The axes of a grid of `keys` whose configurations have the values `configs` (one per key
/// each): per key, its values in order of first appearance.
pub fn axes_of(keys: &[String], configs: &[&[String]]) -> Vec<Axis> {
    keys.iter()
        .enumerate()
        .map(|(k, key)| {
            let mut values: Vec<String> = Vec::new();
            for given in configs {
                if !values.contains(&given[k]) {
                    values.push(given[k].clone());
                }
            }
            Axis {
                key: key.clone(),
                values,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(key: &str, values: &[&str]) -> Axis {
        Axis {
            key: key.into(),
            values: values.iter().map(|v| (*v).to_owned()).collect(),
        }
    }

    #[test]
    fn a_grid_is_the_product_of_the_axes_in_order() {
        let base = WalkConfig::default();
        let axes = [
            axis("feedback.x.k3", &["0", "0.1"]),
            axis("inverse.poles", &["[0.9, 0.9, 0]", "[0.95,0.951,0]"]),
        ];
        let grid = Grid::new(&base, &axes).unwrap();
        assert_eq!(grid.keys, ["feedback.x.k3", "inverse.poles"]);
        assert_eq!(grid.len(), 4);
        assert_eq!(grid.hashes.len(), 4);
        assert_eq!(
            grid.label(1),
            "feedback.x.k3=0 inverse.poles=[0.95,0.951,0]"
        );
        assert_eq!(grid.config(2).feedback.x.k3, 0.1);
        assert_eq!(grid.config(2).inverse.poles, [0.9, 0.9, 0.0]);
        assert_eq!(grid.values(1), ["0", "[0.95,0.951,0]"]);
        assert_eq!(grid.axes(), axes);
        assert_eq!(
            axes[1].to_string(),
            "inverse.poles=[0.9, 0.9, 0],[0.95,0.951,0]"
        );
        // No axes: the base alone.
        let plain = Grid::new(&base, &[]).unwrap();
        assert_eq!((plain.len(), plain.label(0)), (1, String::new()));
    }

    #[test]
    fn bad_axes_fail_before_anything_runs_naming_the_value() {
        let base = WalkConfig::default();
        let e = Grid::new(&base, &[axis("feedback.x.k3", &["0", "99"])]).unwrap_err();
        assert!(e.to_string().starts_with("--set feedback.x.k3=99: "), "{e}");
        let e = Grid::new(
            &base,
            &[axis("plan.steps", &["1"]), axis("plan.steps", &["2"])],
        )
        .unwrap_err();
        assert!(
            matches!(&e, StudyError::DuplicateAxis { axis } if axis == "plan.steps=2"),
            "{e}"
        );
        // Two values of one configuration would give two runs of one id.
        let e = Grid::new(&base, &[axis("feedback.x.k3", &["0.1", "0.10"])]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "feedback.x.k3=0.10: gives the same configuration as feedback.x.k3=0.1"
        );
        let many: Vec<String> = (0..=MAX_CONFIGS).map(|i| format!("{i}")).collect();
        let e = Grid::new(
            &base,
            &[Axis {
                key: "plan.steps".into(),
                values: many,
            }],
        )
        .unwrap_err();
        assert!(matches!(e, StudyError::TooManyConfigurations { .. }), "{e}");
    }
}
