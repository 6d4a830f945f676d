//! Lossless JSON encoding of basepush values, with their JSON Schemas.
//!
//! Channels are JSON (`message_encoding = "json"`, `schema encoding = "jsonschema"`)
//! because Foxglove opens and plots those without any plug-in. Replay compares decoded
//! values bit for bit, so the encoding must be lossless:
//!
//! * finite `f64` are written with the shortest representation that parses back to the
//!   same bits (serde_json's `ryu` output, parsed with `float_roundtrip`); `-0.0` keeps
//!   its sign;
//! * JSON has no NaN or infinity, so those travel as strings: `"NaN"`, `"Infinity"`,
//!   `"-Infinity"`, and a NaN whose bits are not the canonical quiet NaN as
//!   `"NaN:0x<16 hex digits>"`;
//! * `u64`/`u32` are JSON integers (exact in the file; JavaScript viewers see them as
//!   doubles, which is exact below 2⁵³ ns ≈ 104 days of monotonic time).

use serde_json::{Map, Number, Value};

use crate::error::DecodeError;

/// A value with a lossless JSON form and a JSON Schema describing it.
pub trait JsonField: Sized {
    /// The JSON form.
    fn to_json(&self) -> Value;
    /// The value back from its JSON form; an error names what was expected.
    fn from_json(v: &Value) -> Result<Self, DecodeError>;
    /// The JSON Schema of [`JsonField::to_json`]'s output.
    fn schema() -> Value;
}

impl JsonField for f64 {
    fn to_json(&self) -> Value {
        match Number::from_f64(*self) {
            Some(n) => Value::Number(n),
            None => Value::String(non_finite_name(*self)),
        }
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        match v {
            Value::Number(n) => n.as_f64().ok_or_else(|| DecodeError::expected("a number")),
            Value::String(s) => parse_non_finite(s)
                .ok_or_else(|| DecodeError::expected("a number, \"NaN\" or \"±Infinity\"")),
            _ => Err(DecodeError::expected("a number")),
        }
    }

    fn schema() -> Value {
        serde_json::json!({
            "type": ["number", "string"],
            "description": "float64; NaN and infinities as strings"
        })
    }
}

fn non_finite_name(x: f64) -> String {
    if x.is_nan() {
        if x.to_bits() == f64::NAN.to_bits() {
            "NaN".to_owned()
        } else {
            format!("NaN:0x{:016x}", x.to_bits())
        }
    } else if x > 0.0 {
        "Infinity".to_owned()
    } else {
        "-Infinity".to_owned()
    }
}

fn parse_non_finite(s: &str) -> Option<f64> {
    match s {
        "NaN" => Some(f64::NAN),
        "Infinity" => Some(f64::INFINITY),
        "-Infinity" => Some(f64::NEG_INFINITY),
        _ => {
            let hex = s.strip_prefix("NaN:0x")?;
            if hex.len() != 16 {
                return None;
            }
            let x = f64::from_bits(u64::from_str_radix(hex, 16).ok()?);
            x.is_nan().then_some(x)
        }
    }
}

impl JsonField for u64 {
    fn to_json(&self) -> Value {
        Value::Number((*self).into())
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        v.as_u64()
            .ok_or_else(|| DecodeError::expected("an unsigned 64-bit integer"))
    }

    fn schema() -> Value {
        serde_json::json!({ "type": "integer", "minimum": 0 })
    }
}

impl JsonField for u32 {
    fn to_json(&self) -> Value {
        Value::Number((*self).into())
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        v.as_u64()
            .and_then(|x| u32::try_from(x).ok())
            .ok_or_else(|| DecodeError::expected("an unsigned 32-bit integer"))
    }

    fn schema() -> Value {
        serde_json::json!({ "type": "integer", "minimum": 0, "maximum": u32::MAX })
    }
}

impl JsonField for bool {
    fn to_json(&self) -> Value {
        Value::Bool(*self)
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        v.as_bool()
            .ok_or_else(|| DecodeError::expected("a boolean"))
    }

    fn schema() -> Value {
        serde_json::json!({ "type": "boolean" })
    }
}

impl JsonField for String {
    fn to_json(&self) -> Value {
        Value::String(self.clone())
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        v.as_str()
            .map(str::to_owned)
            .ok_or_else(|| DecodeError::expected("a string"))
    }

    fn schema() -> Value {
        serde_json::json!({ "type": "string" })
    }
}

impl<T: JsonField> JsonField for Option<T> {
    fn to_json(&self) -> Value {
        match self {
            Some(x) => x.to_json(),
            None => Value::Null,
        }
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        match v {
            Value::Null => Ok(None),
            v => T::from_json(v).map(Some),
        }
    }

    fn schema() -> Value {
        serde_json::json!({ "anyOf": [ { "type": "null" }, T::schema() ] })
    }
}

impl<T: JsonField + Copy + Default, const N: usize> JsonField for [T; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(JsonField::to_json).collect())
    }

    fn from_json(v: &Value) -> Result<Self, DecodeError> {
        let items = v
            .as_array()
            .filter(|a| a.len() == N)
            .ok_or_else(|| DecodeError::expected_array(N))?;
        let mut out = [T::default(); N];
        for (i, (slot, item)) in out.iter_mut().zip(items).enumerate() {
            *slot = T::from_json(item).map_err(|e| e.at_index(i))?;
        }
        Ok(out)
    }

    fn schema() -> Value {
        serde_json::json!({
            "type": "array",
            "items": T::schema(),
            "minItems": N,
            "maxItems": N
        })
    }
}

/// Reads field `name` of a JSON object (used by [`json_struct!`]).
#[doc(hidden)]
pub fn field<T: JsonField>(obj: &Map<String, Value>, name: &'static str) -> Result<T, DecodeError> {
    match obj.get(name) {
        Some(v) => T::from_json(v).map_err(|e| e.at_field(name)),
        None => Err(DecodeError::missing(name)),
    }
}

/// The schema of the field that `_get` projects to (used by [`json_struct!`] to reach a
/// field's type from its name alone).
#[doc(hidden)]
pub fn schema_of<S, T: JsonField>(_get: fn(&S) -> &T) -> Value {
    T::schema()
}

/// Implements [`JsonField`] for a struct by listing its fields. Listing them all is
/// checked by the compiler (the decoder builds the struct literal), so a field added to
/// a payload cannot be forgotten silently.
#[macro_export]
macro_rules! json_struct {
    ($ty:ty, $title:expr, { $($field:ident),+ $(,)? }) => {
        impl $crate::codec::JsonField for $ty {
            fn to_json(&self) -> ::serde_json::Value {
                let mut m = ::serde_json::Map::new();
                $( m.insert(
                    stringify!($field).to_owned(),
                    $crate::codec::JsonField::to_json(&self.$field),
                ); )+
                ::serde_json::Value::Object(m)
            }

            fn from_json(v: &::serde_json::Value) -> Result<Self, $crate::DecodeError> {
                let obj = v
                    .as_object()
                    .ok_or_else(|| $crate::DecodeError::expected("an object"))?;
                Ok(Self {
                    $( $field: $crate::codec::field(obj, stringify!($field))?, )+
                })
            }

            fn schema() -> ::serde_json::Value {
                let mut props = ::serde_json::Map::new();
                $( props.insert(
                    stringify!($field).to_owned(),
                    $crate::codec::schema_of(|s: &$ty| &s.$field),
                ); )+
                let required = vec![$(::serde_json::Value::String(stringify!($field).to_owned())),+];
                ::serde_json::json!({
                    "title": $title,
                    "type": "object",
                    "properties": props,
                    "required": required
                })
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round(x: f64) -> f64 {
        let text = serde_json::to_string(&x.to_json()).unwrap();
        f64::from_json(&serde_json::from_str(&text).unwrap()).unwrap()
    }

    #[test]
    fn floats_round_trip_bit_for_bit() {
        let odd_nan = f64::from_bits(0x7ff8_0000_dead_beef);
        for x in [
            0.0,
            -0.0,
            1.0 / 3.0,
            0.1 + 0.2,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            -f64::MAX,
            f64::from_bits(0x000f_ffff_ffff_ffff), // largest subnormal
            f64::NAN,
            odd_nan,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(round(x).to_bits(), x.to_bits(), "{x:e}");
        }
    }

    #[test]
    fn random_floats_round_trip() {
        use rand::{RngCore, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..20_000 {
            let x = f64::from_bits(rng.next_u64());
            assert_eq!(round(x).to_bits(), x.to_bits(), "{:#x}", x.to_bits());
        }
    }

    #[test]
    fn bad_values_are_named() {
        assert!(f64::from_json(&Value::Bool(true)).is_err());
        assert!(f64::from_json(&Value::String("nan".into())).is_err());
        assert!(f64::from_json(&Value::String("NaN:0x3ff0000000000000".into())).is_err());
        assert!(u32::from_json(&serde_json::json!(4_294_967_296u64)).is_err());
        assert!(u64::from_json(&serde_json::json!(-1)).is_err());
        assert!(<[u32; 2]>::from_json(&serde_json::json!([1])).is_err());
        let e = <[u32; 2]>::from_json(&serde_json::json!([1, "x"])).unwrap_err();
        assert!(e.to_string().contains("[1]"), "{e}");
    }
}
