//! Every floating-point number of a serialisable value with its field path, read through the
//! value's own `Serialize` implementation, so that a field added to a type is covered without
//! being listed anywhere (the scenario's finiteness check, [`crate::scenario`]).
//!
//! Paths are written as `--set` takes them: struct fields joined by `.`, sequence elements
//! as `[i]`, the components of a `DVec3` as `.x`, `.y`, `.z`, and enum variant names left
//! out (`bodies[0].material.hardening.n`, not `...hardening.Power.n`).

use serde::ser::{self, Serialize};

/// `(path, value)` of every `f32` and `f64` in `value`, in serialisation order.
pub fn floats<T: Serialize + ?Sized>(value: &T) -> Vec<(String, f64)> {
    let mut collector = Collector::default();
    value
        .serialize(&mut collector)
        .expect("collecting numbers cannot fail");
    collector.out
}

#[derive(Default)]
struct Collector {
    path: String,
    out: Vec<(String, f64)>,
}

impl Collector {
    /// Serialise `value` with `segment` appended to the path (`.name` or `[i]`), then take the
    /// segment off again.
    fn nested<T: Serialize + ?Sized>(&mut self, segment: &str, value: &T) -> Result<(), Never> {
        let len = self.path.len();
        if !segment.starts_with('[') && !self.path.is_empty() {
            self.path.push('.');
        }
        self.path.push_str(segment);
        let result = value.serialize(&mut *self);
        self.path.truncate(len);
        result
    }
}

/// The collector never fails; serde asks for an error type all the same.
#[derive(Debug)]
struct Never;

impl std::fmt::Display for Never {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("collecting numbers failed")
    }
}

impl std::error::Error for Never {}

impl ser::Error for Never {
    fn custom<T: std::fmt::Display>(_: T) -> Self {
        Never
    }
}

/// A sequence, tuple or map being collected: the index of its next element, and the
/// component names of a `DVec3`.
struct Elements<'a> {
    collector: &'a mut Collector,
    next: usize,
    components: bool,
}

impl Elements<'_> {
    fn element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Never> {
        let segment = match (self.components, self.next) {
            (true, i @ 0..=2) => ["x", "y", "z"][i].to_string(),
            (_, i) => format!("[{i}]"),
        };
        self.next += 1;
        self.collector.nested(&segment, value)
    }
}

/// Serializer methods for values that hold no float: nothing to collect.
macro_rules! ignored {
    ($($method:ident : $ty:ty),*) => {$(
        fn $method(self, _: $ty) -> Result<(), Never> {
            Ok(())
        }
    )*};
}

impl<'a> ser::Serializer for &'a mut Collector {
    type Ok = ();
    type Error = Never;
    type SerializeSeq = Elements<'a>;
    type SerializeTuple = Elements<'a>;
    type SerializeTupleStruct = Elements<'a>;
    type SerializeTupleVariant = Elements<'a>;
    type SerializeMap = Elements<'a>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Self;

    fn serialize_f64(self, v: f64) -> Result<(), Never> {
        self.out.push((self.path.clone(), v));
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Result<(), Never> {
        self.serialize_f64(v.into())
    }
    ignored!(
        serialize_bool: bool,
        serialize_i8: i8,
        serialize_i16: i16,
        serialize_i32: i32,
        serialize_i64: i64,
        serialize_u8: u8,
        serialize_u16: u16,
        serialize_u32: u32,
        serialize_u64: u64,
        serialize_char: char,
        serialize_str: &str,
        serialize_bytes: &[u8]
    );
    fn serialize_none(self) -> Result<(), Never> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), Never> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Never> {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), Never> {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Never> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), Never> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        value: &T,
    ) -> Result<(), Never> {
        value.serialize(self)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Elements<'a>, Never> {
        Ok(Elements {
            collector: self,
            next: 0,
            components: false,
        })
    }
    fn serialize_tuple(self, len: usize) -> Result<Elements<'a>, Never> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_struct(self, name: &'static str, _: usize) -> Result<Elements<'a>, Never> {
        Ok(Elements {
            collector: self,
            next: 0,
            components: name == "DVec3",
        })
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        len: usize,
    ) -> Result<Elements<'a>, Never> {
        self.serialize_seq(Some(len))
    }
    fn serialize_map(self, len: Option<usize>) -> Result<Elements<'a>, Never> {
        self.serialize_seq(len)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, Never> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self, Never> {
        Ok(self)
    }
}

/// The sequence-like compounds: each element (or field, by position) is numbered.
macro_rules! elements {
    ($($trait:ident :: $method:ident),*) => {$(
        impl ser::$trait for Elements<'_> {
            type Ok = ();
            type Error = Never;
            fn $method<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Never> {
                self.element(value)
            }
            fn end(self) -> Result<(), Never> {
                Ok(())
            }
        }
    )*};
}

elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

/// Map entries are numbered like sequence elements; their keys are not collected.
impl ser::SerializeMap for Elements<'_> {
    type Ok = ();
    type Error = Never;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), Never> {
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Never> {
        self.element(value)
    }
    fn end(self) -> Result<(), Never> {
        Ok(())
    }
}

/// Structs and struct variants: each field by name (the variant's name left out).
macro_rules! fields {
    ($($trait:ident),*) => {$(
        impl ser::$trait for &mut Collector {
            type Ok = ();
            type Error = Never;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                key: &'static str,
                value: &T,
            ) -> Result<(), Never> {
                self.nested(key, value)
            }
            fn end(self) -> Result<(), Never> {
                Ok(())
            }
        }
    )*};
}

fields!(SerializeStruct, SerializeStructVariant);

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[derive(serde::Serialize)]
    enum Law {
        Perfect,
        Power { a: f64, n: f64 },
        Linear(f64),
    }

    #[derive(serde::Serialize)]
    struct Body {
        spacing: f64,
        velocity: DVec3,
        laws: Vec<Law>,
        name: String,
        count: u32,
        extra: Option<f32>,
    }

    /// Struct fields by name, sequence elements by index, `DVec3` components by letter,
    /// variant names left out, integers and strings skipped, `None` absent.
    #[test]
    fn paths_follow_the_set_syntax() {
        let body = Body {
            spacing: 0.5,
            velocity: DVec3::new(1.0, 2.0, f64::NAN),
            laws: vec![
                Law::Perfect,
                Law::Power { a: 3.0, n: 0.1 },
                Law::Linear(7.0),
            ],
            name: "bar".into(),
            count: 9,
            extra: Some(0.25),
        };
        let got = floats(&vec![body]);
        let paths: Vec<&str> = got.iter().map(|(p, _)| p.as_str()).collect();
        assert_eq!(
            paths,
            [
                "[0].spacing",
                "[0].velocity.x",
                "[0].velocity.y",
                "[0].velocity.z",
                "[0].laws[1].a",
                "[0].laws[1].n",
                "[0].laws[2]",
                "[0].extra",
            ]
        );
        assert!(got[3].1.is_nan());
        assert_eq!(got[6].1, 7.0);
        assert_eq!(got[7].1, 0.25);
    }
}
