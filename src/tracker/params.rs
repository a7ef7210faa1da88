//! One definition per tracker hyperparameter: its name (the flag, the sweep axis, the CSV
//! column), its help, its valid values, and how it is read from and written to a
//! [`TrackerConfig`]. The command-line flags, their overrides, the sweep axes, the reproducing
//! command, the CSV columns and the range checks all derive from [`PARAMS`]; a preset's default
//! is the value its [`TrackerConfig::preset`] holds.

use super::config::{Choice, Lifecycle, Matcher, Metric, Motion, OutputRule, TrackerConfig, UpdateFn};

/// A value of one hyperparameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Count(u32),
    /// A number of frames, or unlimited (`None`).
    Age(Option<u32>),
    /// The index of a named value in the parameter's [`Kind::Choice`] list.
    Choice(usize),
}

/// What values a hyperparameter takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A finite real number in `[lo, hi]` (the bounds may be infinite).
    Real { lo: f64, hi: f64 },
    /// A whole number of matches.
    Count,
    /// A number of frames ≥ 1, or `unlimited`.
    MaxAge,
    /// One of these names.
    Choice(&'static [&'static str]),
}

/// One hyperparameter.
pub struct Param {
    /// Its name in the paper's words, kebab-case: the flag is `--{name}`.
    pub name: &'static str,
    /// One line of help, with the paper's symbol.
    pub help: &'static str,
    /// What the flag's value looks like in help texts.
    pub value_name: &'static str,
    pub kind: Kind,
    pub get: fn(&TrackerConfig) -> Value,
    pub set: fn(&mut TrackerConfig, Value),
}

impl std::fmt::Debug for Param {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Param({})", self.name)
    }
}

impl PartialEq for Param {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

fn real(v: Value) -> f64 {
    match v {
        Value::Real(x) => x,
        other => unreachable!("a real value, got {other:?}"),
    }
}

fn count(v: Value) -> u32 {
    match v {
        Value::Count(x) => x,
        other => unreachable!("a count, got {other:?}"),
    }
}

fn age(v: Value) -> Option<u32> {
    match v {
        Value::Age(x) => x,
        other => unreachable!("a max age, got {other:?}"),
    }
}

fn choice<T: Choice>(v: Value) -> T {
    match v {
        Value::Choice(i) => T::ALL[i],
        other => unreachable!("a choice, got {other:?}"),
    }
}

fn index<T: Choice>(t: T) -> Value {
    Value::Choice(T::ALL.iter().position(|&x| x == t).expect("every value is in ALL"))
}

const ANY: Kind = Kind::Real { lo: f64::NEG_INFINITY, hi: f64::INFINITY };

/// Every hyperparameter, in the order of the sweep's CSV columns.
pub static PARAMS: [Param; 12] = [
    Param {
        name: "update",
        help: "Score update function f(ĉ, s)",
        value_name: "FN",
        kind: Kind::Choice(UpdateFn::NAMES),
        get: |c| index(c.update),
        set: |c, v| c.update = choice(v),
    },
    Param {
        name: "score-decay",
        help: "σ, subtracted from every tracklet's score each frame",
        value_name: "SIGMA",
        kind: Kind::Real { lo: 0.0, hi: 1.0 },
        get: |c| Value::Real(c.score_decay),
        set: |c, v| c.score_decay = real(v),
    },
    Param {
        name: "max-age",
        help: "Misses after which a tracklet dies (a number, or `unlimited`)",
        value_name: "N|unlimited",
        kind: Kind::MaxAge,
        get: |c| Value::Age(c.max_age),
        set: |c, v| c.set_max_age(age(v)),
    },
    Param {
        name: "min-hits",
        help: "Matches before a tracklet is output",
        value_name: "N",
        kind: Kind::Count,
        get: |c| Value::Count(c.min_hits),
        set: |c, v| c.set_min_hits(count(v)),
    },
    Param {
        name: "det-th",
        help: "Detection threshold: births at or below it start inactive",
        value_name: "TH",
        kind: ANY,
        get: |c| Value::Real(c.det_th),
        set: |c, v| c.det_th = real(v),
    },
    Param {
        name: "active-th",
        help: "Active threshold: a coasting tracklet stays active while its score is above it",
        value_name: "TH",
        kind: ANY,
        get: |c| Value::Real(c.active_th),
        set: |c, v| c.active_th = real(v),
    },
    Param {
        name: "dlt-th",
        help: "Deletion threshold: a coasting tracklet dies when its score is at or below it",
        value_name: "TH",
        kind: ANY,
        get: |c| Value::Real(c.dlt_th),
        set: |c, v| c.dlt_th = real(v),
    },
    Param {
        name: "motion",
        help: "Motion model / filter",
        value_name: "MODEL",
        kind: Kind::Choice(Motion::NAMES),
        get: |c| index(c.motion),
        set: |c, v| c.motion = choice(v),
    },
    Param {
        name: "metric",
        help: "Association cost",
        value_name: "METRIC",
        kind: Kind::Choice(Metric::NAMES),
        get: |c| index(c.metric),
        set: |c, v| c.set_metric(choice(v)),
    },
    Param {
        name: "matcher",
        help: "Data association algorithm",
        value_name: "MATCHER",
        kind: Kind::Choice(Matcher::NAMES),
        get: |c| index(c.matcher),
        set: |c, v| c.set_matcher(choice(v)),
    },
    Param {
        name: "lifecycle",
        help: "Which death rules run: max-age, score, or both (the reference)",
        value_name: "RULES",
        kind: Kind::Choice(Lifecycle::NAMES),
        get: |c| index(c.lifecycle),
        set: |c, v| c.lifecycle = choice(v),
    },
    Param {
        name: "output-rule",
        help: "Which tracklets are written: the reference's active counter, or AB3DMOT's hits rule",
        value_name: "RULE",
        kind: Kind::Choice(OutputRule::NAMES),
        get: |c| index(c.output_rule),
        set: |c, v| c.output_rule = choice(v),
    },
];

/// The parameter called `name`.
pub fn param(name: &str) -> Option<&'static Param> {
    PARAMS.iter().find(|p| p.name == name)
}

impl Param {
    /// The value as its flag spells it (`0.2`, `unlimited`, `multiplication`).
    pub fn show(&self, v: Value) -> String {
        match (v, self.kind) {
            (Value::Real(x), _) => x.to_string(),
            (Value::Count(n), _) => n.to_string(),
            (Value::Age(a), _) => a.map_or("unlimited".into(), |a| a.to_string()),
            (Value::Choice(i), Kind::Choice(names)) => names[i].to_string(),
            (Value::Choice(i), _) => i.to_string(),
        }
    }

    /// Reads one value as its flag spells it, checked against the valid range.
    pub fn parse(&self, s: &str) -> Result<Value, String> {
        let t = s.trim();
        let v = match self.kind {
            Kind::Real { .. } => Value::Real(t.parse().map_err(|_| format!("{t:?} is not a number"))?),
            Kind::Count => {
                Value::Count(whole(t, 0).map_err(|e| e.unwrap_or_else(|| format!("{t:?} is not a whole number")))?)
            }
            Kind::MaxAge => match t {
                "unlimited" | "inf" | "none" => Value::Age(None),
                _ => Value::Age(Some(whole(t, 1).map_err(|e| {
                    e.unwrap_or_else(|| format!("expected a number of frames or 'unlimited', got {t:?}"))
                })?)),
            },
            Kind::Choice(names) => Value::Choice(
                names
                    .iter()
                    .position(|n| n.eq_ignore_ascii_case(t))
                    .ok_or_else(|| format!("unknown value {t:?} (one of: {})", names.join(", ")))?,
            ),
        };
        self.check(v)?;
        Ok(v)
    }

    /// The values it takes, for its help (issue 28, class 9: `--help` stated no range).
    pub fn range_text(&self) -> Option<String> {
        match self.kind {
            Kind::Real { lo, hi } if lo.is_infinite() && hi.is_infinite() => {
                Some("any finite number: on the scores' own scale, raw logits included".into())
            }
            Kind::Real { lo, hi } => Some(format!("in [{lo}, {hi}]")),
            // Its help says it already (a number, or `unlimited`).
            Kind::MaxAge | Kind::Count | Kind::Choice(_) => None,
        }
    }

    /// Whether `v` is a valid value of this parameter.
    pub fn check(&self, v: Value) -> Result<(), String> {
        match (v, self.kind) {
            (Value::Real(x), Kind::Real { lo, hi }) => {
                if !x.is_finite() {
                    return Err(format!("must be a finite number, got {x}"));
                }
                if x < lo || x > hi {
                    return Err(format!("must be in [{lo}, {hi}], got {}", number_text(x)));
                }
                Ok(())
            }
            (Value::Age(Some(0)), _) => Err("must be at least 1 (or 'unlimited')".into()),
            _ => Ok(()),
        }
    }

    /// Reads a sweep axis: a list `a,b,c`, a range `start:stop:step` (stop included, up to
    /// round-off) for numbers, or `all` for named values.
    pub fn parse_list(&self, s: &str) -> Result<Vec<Value>, String> {
        let values = match self.kind {
            Kind::Choice(names) if s.trim() == "all" => (0..names.len()).map(Value::Choice).collect(),
            Kind::Real { .. } | Kind::Count | Kind::MaxAge if s.contains(':') => {
                range(s)?.into_iter().map(|x| self.parse(&x.to_string())).collect::<Result<_, _>>()?
            }
            _ => s.split(',').map(|t| self.parse(t)).collect::<Result<Vec<_>, _>>()?,
        };
        if values.is_empty() {
            return Err("no values".into());
        }
        Ok(values)
    }
}

/// A whole number in [lo, 2³²−1]; `Err(Some(_))` for one out of that range (with the range),
/// `Err(None)` for text that is not a whole number.
fn whole(t: &str, lo: u32) -> Result<u32, Option<String>> {
    // As u128's parse reads them (a leading `+`), after a `-` that puts them out of range.
    let digits = t.strip_prefix('-').unwrap_or(t);
    let digits = digits.strip_prefix('+').unwrap_or(digits);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(None);
    }
    t.parse().map_err(|_| Some(format!("must be in [{lo}, {}], got {t}", u32::MAX)))
}

/// The values of `start:stop:step`, stop included up to round-off, each rounded to 1e-9 so
/// that 0 + 0.05 · 3 reads 0.15.
pub fn range(s: &str) -> Result<Vec<f64>, String> {
    let p: Vec<&str> = s.split(':').collect();
    let [a, b, st] = p[..] else { return Err("a range is start:stop:step".into()) };
    let num = |t: &str, what: &str| t.trim().parse::<f64>().map_err(|_| format!("bad {what}"));
    let (a, b, st) = (num(a, "start")?, num(b, "stop")?, num(st, "step")?);
    if st.is_nan() || st <= 0.0 || !a.is_finite() || !b.is_finite() || b < a {
        return Err("needs start ≤ stop and a positive step".into());
    }
    let n = ((b - a) / st + 1e-9).floor();
    if n > 10_000.0 {
        return Err("more than 10000 values".into());
    }
    Ok((0..=n as usize).map(|i| ((a + st * i as f64) * 1e9).round() / 1e9).collect())
}

/// The `cbmot track` flags that give exactly this configuration.
pub fn flags(c: &TrackerConfig) -> String {
    let words: Vec<String> = PARAMS.iter().map(|p| format!("--{} {}", p.name, p.show((p.get)(c)))).collect();
    words.join(" ")
}

/// Checks every parameter's value; the first bad one is named.
pub fn check_all(c: &TrackerConfig) -> Result<(), String> {
    for p in &PARAMS {
        p.check((p.get)(c)).map_err(|e| format!("{}: {e}", p.name))?;
    }
    Ok(())
}

/// A number as a message says it: as Rust prints it, unless that is long (1e308 is 309
/// digits, 1e-320 over 300; issue 28, class 9), then in exponent form. Both parse back.
pub fn number_text(x: f64) -> String {
    let plain = format!("{x}");
    if plain.len() > 24 {
        format!("{x:e}")
    } else {
        plain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracker::config::Preset;

    #[test]
    fn every_parameter_reads_back_what_it_writes() {
        for preset in Preset::ALL {
            let c = TrackerConfig::preset(*preset);
            for p in &PARAMS {
                let v = (p.get)(&c);
                assert_eq!(p.parse(&p.show(v)), Ok(v), "{} of {}", p.name, preset.name());
                let mut d = TrackerConfig::preset(Preset::CountBased);
                (p.set)(&mut d, v);
                assert_eq!((p.get)(&d), v, "{}", p.name);
            }
        }
    }

    #[test]
    fn names_are_unique_and_kebab_case() {
        for (i, p) in PARAMS.iter().enumerate() {
            assert!(p.name.chars().all(|ch| ch.is_ascii_lowercase() || ch == '-'), "{}", p.name);
            assert!(PARAMS[..i].iter().all(|q| q.name != p.name), "{}", p.name);
        }
    }

    #[test]
    fn ranges_and_lists() {
        let sd = param("score-decay").unwrap();
        assert_eq!(range("0:0.5:0.1").unwrap(), vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
        assert!(range("0:1").is_err() && range("1:0:0.1").is_err() && range("0:1:0").is_err());
        assert_eq!(sd.parse_list("0, 0.15").unwrap(), vec![Value::Real(0.0), Value::Real(0.15)]);
        assert!(sd.parse_list("0,x").unwrap_err().contains("\"x\""));
        assert!(sd.parse("2").unwrap_err().contains("[0, 1]"));
        assert!(sd.parse("NaN").unwrap_err().contains("finite"));
        let age = param("max-age").unwrap();
        assert_eq!(age.parse_list("1,unlimited").unwrap(), vec![Value::Age(Some(1)), Value::Age(None)]);
        assert_eq!(
            age.parse_list("1:5:2").unwrap(),
            vec![Value::Age(Some(1)), Value::Age(Some(3)), Value::Age(Some(5))]
        );
        assert!(age.parse("0").is_err());
        assert_eq!(age.parse("4294967296").unwrap_err(), "must be in [1, 4294967295], got 4294967296");
        let hits = param("min-hits").unwrap();
        assert_eq!(hits.parse("-1").unwrap_err(), "must be in [0, 4294967295], got -1");
        assert!(hits.parse("1.5").unwrap_err().contains("not a whole number"));
        let up = param("update").unwrap();
        assert_eq!(up.parse_list("all").unwrap().len(), 5);
        assert!(up.parse("mul").unwrap_err().contains("parallel-addition"));
        assert!(param("min-hits").unwrap().parse_list("0:2:0.5").unwrap_err().contains("whole number"));
    }

    #[test]
    fn flags_name_every_parameter() {
        let f = flags(&TrackerConfig::preset(Preset::Cbmot));
        assert!(f.starts_with("--update multiplication --score-decay 0.2 --max-age 40 "), "{f}");
        assert_eq!(f.matches("--").count(), PARAMS.len());
    }

    #[test]
    fn numbers_in_messages_stay_short_and_parse_back() {
        for x in [0.1, 4294967296.0, 1e308, 1e-320, -2.5e-7, 123456.789] {
            let t = number_text(x);
            assert!(t.len() <= 24, "{t}");
            assert_eq!(t.parse::<f64>().unwrap(), x);
        }
        assert_eq!(number_text(0.1), "0.1");
        assert_eq!(number_text(1e308), "1e308");
    }
}
