//! A clap value parser for flags that take one of a fixed set of names.
//!
//! The names and their parsing live beside the types they name, in the libraries (which do not
//! depend on clap); this parser shows clap the list, so that `--help`, the manual page and the
//! shell completions list the choices, and a bad value gets clap's one-line error listing them.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::error::ErrorKind;
use std::ffi::OsStr;

/// Parses a flag's value with a library's parser, listing the names it takes.
#[derive(Clone)]
pub struct Choice<T> {
    names: Vec<&'static str>,
    parse: fn(&str) -> Option<T>,
}

/// The parser for a flag whose value is one of `names`, turned into a value by `parse` (which
/// may also take spellings that are not listed, such as aliases or other letter cases).
pub fn choice<T>(names: &[&'static str], parse: fn(&str) -> Option<T>) -> Choice<T> {
    Choice {
        names: names.to_vec(),
        parse,
    }
}

impl<T: Clone + Send + Sync + 'static> TypedValueParser for Choice<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        if let Some(v) = value.to_str().and_then(self.parse) {
            return Ok(v);
        }
        // Not a name this flag takes: clap's own message, which lists the choices.
        PossibleValuesParser::new(self.names.iter().map(|n| PossibleValue::new(*n)))
            .parse_ref(cmd, arg, value)?;
        // A listed name that `parse` refuses (the unit test below rules this out).
        Err(clap::Error::raw(
            ErrorKind::InvalidValue,
            format!("{} is listed but not accepted", value.to_string_lossy()),
        )
        .with_cmd(cmd))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(self.names.iter().map(|n| PossibleValue::new(*n))))
    }
}

impl<T> Choice<T> {
    /// Whether `parse` takes every listed name (checked by the tests of `args`).
    #[cfg(test)]
    pub fn takes_every_name(&self) -> bool {
        self.names.iter().all(|n| (self.parse)(n).is_some())
    }
}
