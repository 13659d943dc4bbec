//! Closed sets of values that travel as a `u32` (in a message) or as a name (in a file or on
//! the command line): one table per set, so decoding is written once.

use std::fmt;

/// A value of a closed set, with its wire code and its name.
pub trait Code: Sized + Copy + PartialEq + 'static {
    /// Every value, in code order.
    const ALL: &'static [Self];
    /// What the set is called in an error ("role", "task", …).
    const WHAT: &'static str;
    fn code(self) -> u32;
    fn name(self) -> &'static str;
    /// The value sent as `code`, if there is one.
    fn from_code(code: u32) -> Option<Self> {
        Self::ALL.iter().copied().find(|c| c.code() == code)
    }
    /// The value called `name`, or an error that lists the names.
    fn from_name(name: &str) -> Result<Self, UnknownName> {
        Self::ALL.iter().copied().find(|c| c.name() == name).ok_or_else(|| UnknownName {
            what: Self::WHAT,
            found: name.to_string(),
            expected: Self::ALL.iter().map(|c| c.name()).collect(),
        })
    }
}

/// A name that is not one of its set's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    pub what: &'static str,
    pub found: String,
    pub expected: Vec<&'static str>,
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} `{}`: expected ", self.what, self.found)?;
        for (i, n) in self.expected.iter().enumerate() {
            let sep = match i {
                0 => "",
                i if i + 1 == self.expected.len() => " or ",
                _ => ", ",
            };
            write!(f, "{sep}{n}")?;
        }
        Ok(())
    }
}

impl std::error::Error for UnknownName {}

/// Declares an enum whose variants have a `u32` code and a name, and its [`Code`] table;
/// `FromStr` parses the names.
#[macro_export]
macro_rules! codes {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident: $what:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $code:literal => $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u32)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant = $code ),+
        }
        impl $crate::code::Code for $name {
            const ALL: &'static [Self] = &[$(Self::$variant),+];
            const WHAT: &'static str = $what;
            fn code(self) -> u32 {
                self as u32
            }
            fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $text),+
                }
            }
        }
        impl $name {
            /// This value's name (as [`Code::name`](crate::code::Code::name), without the trait in scope).
            pub fn name(self) -> &'static str {
                <Self as $crate::code::Code>::name(self)
            }
        }
        impl ::std::str::FromStr for $name {
            type Err = $crate::code::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                <Self as $crate::code::Code>::from_name(s)
            }
        }
        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str($crate::code::Code::name(*self))
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    codes! {
        enum Colour: "colour" { Red = 1 => "red", Green = 2 => "green", Blue = 7 => "blue" }
    }

    #[test]
    fn codes_and_names_round_trip_and_unknowns_list_the_names() {
        for c in Colour::ALL {
            assert_eq!(Colour::from_code(c.code()), Some(*c));
            assert_eq!(c.name().parse::<Colour>(), Ok(*c));
        }
        assert_eq!(Colour::from_code(3), None);
        let e = "mauve".parse::<Colour>().unwrap_err();
        assert_eq!(e.to_string(), "unknown colour `mauve`: expected red, green or blue");
        assert_eq!(Colour::Blue.to_string(), "blue");
    }
}
