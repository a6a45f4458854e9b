//! Values of flags that are more than one number (`640x480`, `X,Y,Z`), parsed by clap, so a
//! malformed one is a usage error (exit 2) like any other malformed flag.

use std::str::FromStr;

/// Two numbers written `AxB` (an image size, a ground area).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Size<T>(pub [T; 2]);

impl<T: FromStr + Copy> FromStr for Size<T> {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        s.split_once('x')
            .and_then(|(a, b)| Some(Size([a.trim().parse().ok()?, b.trim().parse().ok()?])))
            .ok_or_else(|| format!("'{s}' is not two numbers AxB (say 640x480)"))
    }
}

impl<T: std::fmt::Display> std::fmt::Display for Size<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.0[0], self.0[1])
    }
}

/// Exactly `N` finite numbers written `A,B,...` (a point, a matrix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numbers<const N: usize>(pub [f64; N]);

impl<const N: usize> FromStr for Numbers<N> {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parsed: Vec<f64> = s
            .split(',')
            .map(|v| v.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| format!("'{s}' is not a list of finite numbers, A,B,..."))?;
        parsed.try_into().map(Numbers).map_err(|v: Vec<f64>| format!("{} number(s) where {N} are needed", v.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_number_lists_parse_or_say_why_not() {
        assert_eq!("640x480".parse::<Size<usize>>(), Ok(Size([640, 480])));
        assert_eq!("2.5x10".parse::<Size<f64>>(), Ok(Size([2.5, 10.0])));
        assert!("96x".parse::<Size<usize>>().unwrap_err().contains("'96x'"));
        assert_eq!("1,-2,3".parse::<Numbers<3>>(), Ok(Numbers([1.0, -2.0, 3.0])));
        assert_eq!("1,2".parse::<Numbers<3>>().unwrap_err(), "2 number(s) where 3 are needed");
        assert!("1,NaN,3".parse::<Numbers<3>>().is_err());
    }
}
