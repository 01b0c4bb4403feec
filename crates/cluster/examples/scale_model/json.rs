//! A small JSON reader (objects, arrays, strings without escapes beyond `\"` and `\\`,
//! numbers, true/false/null) for the per-item timing files that `mpi_bench` writes.

use std::collections::BTreeMap;

/// A parsed JSON value.
#[derive(Clone, Debug, PartialEq)]
pub enum Json {
    /// `null`.
    Null,
    /// `true` or `false`.
    Bool(bool),
    /// Any number, as f64.
    Number(f64),
    /// A string.
    Text(String),
    /// An array.
    List(Vec<Json>),
    /// An object.
    Object(BTreeMap<String, Json>),
}

impl Json {
    /// Parses a whole document; the error names the byte offset of the problem.
    pub fn parse(text: &str) -> Result<Json, String> {
        let mut p = Parser {
            s: text.as_bytes(),
            at: 0,
        };
        let v = p.value()?;
        p.space();
        if p.at != p.s.len() {
            return Err(format!("trailing text at byte {}", p.at));
        }
        Ok(v)
    }

    /// The member `key` of an object.
    pub fn get(&self, key: &str) -> Result<&Json, String> {
        match self {
            Json::Object(m) => m.get(key).ok_or(format!("no field {key:?}")),
            _ => Err(format!("not an object where {key:?} was expected")),
        }
    }

    /// The number of member `key`.
    pub fn num(&self, key: &str) -> Result<f64, String> {
        match self.get(key)? {
            Json::Number(x) => Ok(*x),
            _ => Err(format!("field {key:?} is not a number")),
        }
    }

    /// The string of member `key`.
    pub fn text(&self, key: &str) -> Result<&str, String> {
        match self.get(key)? {
            Json::Text(s) => Ok(s),
            _ => Err(format!("field {key:?} is not a string")),
        }
    }

    /// The array of member `key`.
    pub fn list(&self, key: &str) -> Result<&[Json], String> {
        match self.get(key)? {
            Json::List(v) => Ok(v),
            _ => Err(format!("field {key:?} is not an array")),
        }
    }
}

struct Parser<'a> {
    s: &'a [u8],
    at: usize,
}

impl Parser<'_> {
    fn space(&mut self) {
        while self.s.get(self.at).is_some_and(|c| c.is_ascii_whitespace()) {
            self.at += 1;
        }
    }

    fn eat(&mut self, c: u8) -> Result<(), String> {
        self.space();
        if self.s.get(self.at) == Some(&c) {
            self.at += 1;
            Ok(())
        } else {
            Err(format!("expected '{}' at byte {}", c as char, self.at))
        }
    }

    fn value(&mut self) -> Result<Json, String> {
        self.space();
        match self.s.get(self.at) {
            Some(b'{') => {
                self.at += 1;
                let mut m = BTreeMap::new();
                self.space();
                if self.s.get(self.at) == Some(&b'}') {
                    self.at += 1;
                    return Ok(Json::Object(m));
                }
                loop {
                    self.space();
                    let Json::Text(key) = self.value()? else {
                        return Err(format!("object key is not a string at byte {}", self.at));
                    };
                    self.eat(b':')?;
                    m.insert(key, self.value()?);
                    self.space();
                    match self.s.get(self.at) {
                        Some(b',') => self.at += 1,
                        Some(b'}') => {
                            self.at += 1;
                            return Ok(Json::Object(m));
                        }
                        _ => return Err(format!("expected ',' or '}}' at byte {}", self.at)),
                    }
                }
            }
            Some(b'[') => {
                self.at += 1;
                let mut v = Vec::new();
                self.space();
                if self.s.get(self.at) == Some(&b']') {
                    self.at += 1;
                    return Ok(Json::List(v));
                }
                loop {
                    v.push(self.value()?);
                    self.space();
                    match self.s.get(self.at) {
                        Some(b',') => self.at += 1,
                        Some(b']') => {
                            self.at += 1;
                            return Ok(Json::List(v));
                        }
                        _ => return Err(format!("expected ',' or ']' at byte {}", self.at)),
                    }
                }
            }
            Some(b'"') => {
                self.at += 1;
                let mut out = Vec::new();
                loop {
                    match self.s.get(self.at) {
                        None => return Err("unterminated string".into()),
                        Some(b'"') => break,
                        Some(b'\\') => {
                            self.at += 1;
                            out.push(*self.s.get(self.at).ok_or("unterminated string")?);
                        }
                        Some(&c) => out.push(c),
                    }
                    self.at += 1;
                }
                self.at += 1;
                String::from_utf8(out)
                    .map(Json::Text)
                    .map_err(|_| "string is not UTF-8".into())
            }
            Some(_) => {
                let start = self.at;
                while self
                    .s
                    .get(self.at)
                    .is_some_and(|c| !b",]} \t\r\n".contains(c))
                {
                    self.at += 1;
                }
                let word = std::str::from_utf8(&self.s[start..self.at]).unwrap_or("");
                match word {
                    "null" => Ok(Json::Null),
                    "true" => Ok(Json::Bool(true)),
                    "false" => Ok(Json::Bool(false)),
                    _ => word
                        .parse::<f64>()
                        .map(Json::Number)
                        .map_err(|_| format!("bad value {word:?} at byte {start}")),
                }
            }
            None => Err("unexpected end of input".into()),
        }
    }
}
