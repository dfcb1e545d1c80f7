//! Query parameters, parsed by hand so that every bad value gets a message that names the
//! parameter and what it accepts, and an unknown parameter (a typo) is refused instead of
//! silently ignored.

use crate::error::ApiError;
use std::collections::BTreeMap;
use std::str::FromStr;

/// Largest page a list endpoint returns.
pub const MAX_LIMIT: u32 = 1000;
/// Page size when `limit` is not given.
pub const DEFAULT_LIMIT: u32 = 100;

/// The query string of one request, consumed parameter by parameter.
pub struct Params {
    left: BTreeMap<String, String>,
}

impl Params {
    /// Parses a raw query string (`None` = no query).
    pub fn parse(query: Option<&str>) -> Result<Params, ApiError> {
        let mut left = BTreeMap::new();
        for (k, v) in form_urlencoded(query.unwrap_or("")) {
            if left.insert(k.clone(), v).is_some() {
                return Err(ApiError::BadRequest(format!(
                    "query parameter {k:?} is given more than once"
                )));
            }
        }
        Ok(Params { left })
    }

    /// The raw text of `name` (an empty value counts as absent).
    pub fn text(&mut self, name: &str) -> Option<String> {
        self.left.remove(name).filter(|v| !v.is_empty())
    }

    /// `name` parsed as `T`; `what` says what it accepts.
    pub fn get<T: FromStr>(&mut self, name: &str, what: &str) -> Result<Option<T>, ApiError> {
        match self.text(name) {
            None => Ok(None),
            Some(v) => v.parse().map(Some).map_err(|_| {
                ApiError::BadRequest(format!("{name} must be {what}, got {:?}", clip(&v)))
            }),
        }
    }

    /// `name` as a value of one of our enums (maneuver, class, pair kind), whose parse
    /// error already lists what it accepts.
    pub fn choice<T>(&mut self, name: &str) -> Result<Option<T>, ApiError>
    where
        T: FromStr<Err = urbanflow::types::ParseEnumError>,
    {
        match self.text(name) {
            None => Ok(None),
            Some(v) => v
                .parse()
                .map(Some)
                .map_err(|e: urbanflow::types::ParseEnumError| {
                    ApiError::BadRequest(format!(
                        "{name} must be one of: {}(got {:?})",
                        e.expected,
                        clip(&v)
                    ))
                }),
        }
    }

    /// `limit`: 1..=MAX_LIMIT, DEFAULT_LIMIT when absent.
    pub fn limit(&mut self) -> Result<u32, ApiError> {
        let what = format!("an integer from 1 to {MAX_LIMIT}");
        match self.get::<i64>("limit", &what)? {
            None => Ok(DEFAULT_LIMIT),
            Some(n) if (1..=i64::from(MAX_LIMIT)).contains(&n) => Ok(n as u32),
            Some(n) => Err(ApiError::BadRequest(format!(
                "limit must be {what}, got {n}"
            ))),
        }
    }

    /// A non-negative integer `name` (frames, sections, lanes).
    pub fn count(&mut self, name: &str) -> Result<Option<u32>, ApiError> {
        self.get::<u32>(name, "a non-negative integer")
    }

    /// A boolean flag (`true`/`false`/`1`/`0`).
    pub fn flag(&mut self, name: &str) -> Result<bool, ApiError> {
        match self.text(name).as_deref() {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") => Ok(true),
            Some(v) => Err(ApiError::BadRequest(format!(
                "{name} must be true or false, got {:?}",
                clip(v)
            ))),
        }
    }

    /// Refuses whatever was not consumed.
    pub fn finish(self) -> Result<(), ApiError> {
        match self.left.keys().next() {
            None => Ok(()),
            Some(k) => Err(ApiError::BadRequest(format!(
                "unknown query parameter {:?}",
                clip(k)
            ))),
        }
    }
}

/// A path segment parsed as an integer id.
pub fn path_id(what: &str, raw: &str) -> Result<i64, ApiError> {
    raw.parse::<i64>().ok().filter(|&v| v >= 0).ok_or_else(|| {
        ApiError::BadRequest(format!(
            "{what} must be a non-negative integer, got {:?}",
            clip(raw)
        ))
    })
}

/// Echoed values are cut short: an error message never carries a whole attack string.
fn clip(v: &str) -> String {
    v.chars().take(64).collect()
}

/// `application/x-www-form-urlencoded` pairs (`+` is a space, `%XX` a byte).
fn form_urlencoded(q: &str) -> impl Iterator<Item = (String, String)> + '_ {
    q.split('&').filter(|s| !s.is_empty()).map(|pair| {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        (decode(k), decode(v))
    })
}

fn decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'+' => out.push(b' '),
            b'%' if i + 2 < b.len() => match (hex(b[i + 1]), hex(b[i + 2])) {
                (Some(h), Some(l)) => {
                    out.push(h * 16 + l);
                    i += 2;
                }
                _ => out.push(b'%'),
            },
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn hex(c: u8) -> Option<u8> {
    (c as char).to_digit(16).map(|d| d as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_percent_and_plus() {
        let got: Vec<_> = form_urlencoded("a=1%2C2&b=x+y&c=%zz&d&e=%C3%A9%").collect();
        assert_eq!(
            got,
            [
                ("a".into(), "1,2".into()),
                ("b".into(), "x y".into()),
                ("c".into(), "%zz".into()),
                ("d".into(), "".into()),
                ("e".into(), "é%".into())
            ]
        );
    }

    #[test]
    fn bad_values_name_the_parameter() {
        let mut p = Params::parse(Some("limit=-3&lane=x&maneuver=XX")).unwrap();
        let e = p.limit().unwrap_err().to_string();
        assert!(e.contains("limit must be an integer from 1 to 1000"), "{e}");
        let e = p.count("lane").unwrap_err().to_string();
        assert!(e.contains("lane must be a non-negative integer"), "{e}");
        let e = p
            .choice::<urbanflow::types::Maneuver>("maneuver")
            .unwrap_err()
            .to_string();
        assert!(e.contains("GS"), "{e}");
        assert!(Params::parse(Some("a=1&a=2")).is_err());
        let mut p = Params::parse(Some("typo=1")).unwrap();
        assert_eq!(p.limit().unwrap(), DEFAULT_LIMIT);
        assert!(p.finish().unwrap_err().to_string().contains("typo"));
    }
}
