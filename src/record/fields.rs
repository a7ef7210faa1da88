//! Per-instance text and number columns built straight into Arrow arrays: one buffer per
//! column instead of a `String` and an owned component per instance. A replay of the
//! 150-scene benchmark set writes about eight million labels and field values; through the
//! generic `Loggable` path (a `Vec<Option<_>>` and an allocation per value) that was the
//! largest single cost of recording. The arrays and descriptors are the ones the SDK makes
//! (tests below compare them), so the recording's content does not change.

use std::fmt::Write as _;
use std::sync::Arc;

use rerun::external::arrow::array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Float64Array, ListArray, StringArray, UInt16Array, UInt32Array,
};
use rerun::external::arrow::buffer::{Buffer, OffsetBuffer, ScalarBuffer};
use rerun::external::arrow::datatypes::{DataType, Field};
use rerun::{
    ArchetypeName, Arrows3D, AsComponents, Boxes3D, Component, ComponentDescriptor, ComponentIdentifier, LineStrips3D,
    Points3D, Rgba32, SerializedComponentBatch,
};

/// Text values written one after another into one buffer.
#[derive(Default)]
pub struct TextColumn {
    buf: String,
    ends: Vec<usize>,
}

impl TextColumn {
    /// One value per item, written by `write` (e.g. `|s, b| write!(s, "T{}", b.id)`).
    pub fn of<T>(items: impl IntoIterator<Item = T>, mut write: impl FnMut(&mut String, T)) -> Self {
        let items = items.into_iter();
        let mut col = TextColumn { buf: String::new(), ends: Vec::with_capacity(items.size_hint().0) };
        for it in items {
            write(&mut col.buf, it);
            col.ends.push(col.buf.len());
        }
        col
    }

    /// Appends one value.
    pub fn push(&mut self, text: &str) {
        self.buf.push_str(text);
        self.ends.push(self.buf.len());
    }

    /// The same text `n` times.
    pub fn repeat(text: &str, n: usize) -> Self {
        Self::of(0..n, |s, _| s.push_str(text))
    }

    /// As an Arrow `Utf8` array (what `rerun::components::Text` serializes to), or `None` when
    /// the column is over Arrow's 2 GiB offset range (the SDK would panic; the caller skips it).
    pub fn array(self) -> Option<ArrayRef> {
        let mut offsets = Vec::with_capacity(self.ends.len() + 1);
        offsets.push(0i32);
        for e in self.ends {
            offsets.push(i32::try_from(e).ok()?);
        }
        let offsets = OffsetBuffer::new(ScalarBuffer::from(offsets));
        let array = StringArray::try_new(offsets, Buffer::from(self.buf.into_bytes()), None).ok()?;
        Some(Arc::new(array))
    }
}

/// Writes `args` into `s` (a `String` never fails to take a write).
pub fn put(s: &mut String, args: std::fmt::Arguments) {
    let _ = s.write_fmt(args);
}

/// `texts!(items, |b| "T{} c={:.2}", b.id, b.score)`: a [`TextColumn`] of one formatted value
/// per item.
macro_rules! texts {
    ($items:expr, |$x:pat_param| $($fmt:tt)+) => {
        $crate::record::fields::TextColumn::of($items, |s, $x| $crate::record::fields::put(s, format_args!($($fmt)+)))
    };
}
pub(crate) use texts;

/// A batch for an archetype's own component (e.g. `Boxes3D::descriptor_labels()`).
pub fn batch(column: TextColumn, descriptor: ComponentDescriptor) -> Option<SerializedComponentBatch> {
    column.array().map(|a| SerializedComponentBatch::new(a, descriptor))
}

/// Float32 tuples (positions, half sizes, vectors, quaternions as xyzw) as the SDK writes them:
/// `FixedSizeList<Float32 "item", N>` without nulls.
pub fn f32_tuples<const N: usize>(items: impl IntoIterator<Item = [f32; N]>) -> ArrayRef {
    let flat: Vec<f32> = items.into_iter().flatten().collect();
    let item = Arc::new(Field::new("item", DataType::Float32, false));
    Arc::new(FixedSizeListArray::new(item, N as i32, Arc::new(Float32Array::from(flat)), None))
}

/// Two-point line strips (`LineStrip3D`: `List<FixedSizeList<Float32, 3>>`).
fn segments(items: impl IntoIterator<Item = [[f32; 3]; 2]>) -> ArrayRef {
    let points = f32_tuples(items.into_iter().flatten());
    let n = points.len() / 2;
    let offsets = OffsetBuffer::new(ScalarBuffer::from((0..=n).map(|i| (2 * i) as i32).collect::<Vec<_>>()));
    let item = Arc::new(Field::new("item", points.data_type().clone(), false));
    Arc::new(ListArray::new(item, offsets, points, None))
}

fn column(array: ArrayRef, descriptor: ComponentDescriptor) -> Option<SerializedComponentBatch> {
    Some(SerializedComponentBatch::new(array, descriptor))
}

/// `Boxes3D::from_centers_and_half_sizes(centers, half_sizes).with_quaternions(quaternions)`.
pub fn boxes(
    centers: impl IntoIterator<Item = [f32; 3]>,
    half_sizes: impl IntoIterator<Item = [f32; 3]>,
    quaternions: impl IntoIterator<Item = [f32; 4]>,
) -> Boxes3D {
    let mut b = Boxes3D::update_fields();
    b.half_sizes = column(f32_tuples(half_sizes), Boxes3D::descriptor_half_sizes());
    b.centers = column(f32_tuples(centers), Boxes3D::descriptor_centers());
    b.quaternions = column(f32_tuples(quaternions), Boxes3D::descriptor_quaternions());
    b
}

/// `Points3D::new(positions)`.
pub fn points(positions: impl IntoIterator<Item = [f32; 3]>) -> Points3D {
    let mut p = Points3D::update_fields();
    p.positions = column(f32_tuples(positions), Points3D::descriptor_positions());
    p
}

/// `Arrows3D::from_vectors(vectors).with_origins(origins)`.
pub fn arrows(vectors: impl IntoIterator<Item = [f32; 3]>, origins: impl IntoIterator<Item = [f32; 3]>) -> Arrows3D {
    let mut a = Arrows3D::update_fields();
    a.vectors = column(f32_tuples(vectors), Arrows3D::descriptor_vectors());
    a.origins = column(f32_tuples(origins), Arrows3D::descriptor_origins());
    a
}

/// `LineStrips3D::new(…)` of two-point strips.
pub fn lines(ends: impl IntoIterator<Item = [[f32; 3]; 2]>) -> LineStrips3D {
    let mut l = LineStrips3D::update_fields();
    l.strips = column(segments(ends), LineStrips3D::descriptor_strips());
    l
}

/// Per-instance colours (`Color`: `UInt32`), for the archetypes that carry them.
pub trait Colored: Sized {
    fn colored(self, colors: impl IntoIterator<Item = Rgba32>) -> Self;
}

macro_rules! colored {
    ($($t:ty),*) => {$(
        impl Colored for $t {
            fn colored(mut self, colors: impl IntoIterator<Item = Rgba32>) -> Self {
                let a: ArrayRef = Arc::new(UInt32Array::from_iter_values(colors.into_iter().map(|c| c.0)));
                self.colors = column(a, <$t>::descriptor_colors());
                self
            }
        }
    )*};
}
colored!(Boxes3D, Points3D, Arrows3D, LineStrips3D);

/// `Boxes3D::with_class_ids` (`ClassId`: `UInt16`).
pub trait Classed {
    fn classed(self, ids: impl IntoIterator<Item = u16>) -> Self;
}

impl Classed for Boxes3D {
    fn classed(mut self, ids: impl IntoIterator<Item = u16>) -> Self {
        let a: ArrayRef = Arc::new(UInt16Array::from_iter_values(ids));
        self.class_ids = column(a, Boxes3D::descriptor_class_ids());
        self
    }
}

/// Labels from a [`TextColumn`], for the archetypes that carry them.
pub trait Labelled: Sized {
    fn labelled(self, labels: TextColumn) -> Self;
}

macro_rules! labelled {
    ($($t:ty),*) => {$(
        impl Labelled for $t {
            fn labelled(mut self, labels: TextColumn) -> Self {
                self.labels = batch(labels, <$t>::descriptor_labels());
                self
            }
        }
    )*};
}
labelled!(Boxes3D, Points3D, LineStrips3D);

/// The fields of one kind of instance (`cbmot.Tracklet`, `cbmot.Detection`, …), one value per
/// instance: the components `rerun::DynamicArchetype` would make, in the order given.
pub struct Fields {
    archetype: ArchetypeName,
    batches: Vec<SerializedComponentBatch>,
}

impl Fields {
    pub fn new(archetype: &'static str) -> Self {
        Fields { archetype: archetype.into(), batches: Vec::new() }
    }

    /// What `DynamicArchetype::with_component::<C>(field, …)` names the component.
    fn descriptor<C: Component>(&self, field: &str) -> ComponentDescriptor {
        ComponentDescriptor {
            archetype: Some(self.archetype),
            component: ComponentIdentifier::from_archetype_field(self.archetype, field),
            component_type: Some(C::name()),
        }
    }

    fn with(mut self, descriptor: ComponentDescriptor, array: Option<ArrayRef>) -> Self {
        if let Some(a) = array {
            self.batches.retain(|b| b.descriptor.component != descriptor.component);
            self.batches.push(SerializedComponentBatch::new(a, descriptor));
        }
        self
    }

    /// Numbers, as `rerun::components::Scalar` (NaN where an instance has none).
    pub fn scalars(self, field: &str, values: impl IntoIterator<Item = f64>) -> Self {
        let array: ArrayRef = Arc::new(Float64Array::from_iter_values(values));
        let d = self.descriptor::<rerun::components::Scalar>(field);
        self.with(d, Some(array))
    }

    /// Text, as `rerun::components::Text`.
    pub fn texts(self, field: &str, column: TextColumn) -> Self {
        let d = self.descriptor::<rerun::components::Text>(field);
        self.with(d, column.array())
    }
}

impl AsComponents for Fields {
    fn as_serialized_batches(&self) -> Vec<SerializedComponentBatch> {
        self.batches.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rerun::components::{Scalar, Text};
    use rerun::{Boxes3D, DynamicArchetype};

    fn sorted(mut v: Vec<SerializedComponentBatch>) -> Vec<(ComponentDescriptor, ArrayRef)> {
        v.sort_by(|a, b| a.descriptor.component.as_str().cmp(b.descriptor.component.as_str()));
        v.into_iter().map(|b| (b.descriptor, b.array)).collect()
    }

    #[test]
    fn fields_are_what_the_dynamic_archetype_makes() {
        let ids = [3u32, 17, 250];
        let scores = [0.5, f64::NAN, 1.0];
        let ours = Fields::new("cbmot.Tracklet")
            .texts("id", TextColumn::of(ids, |s, id| put(s, format_args!("T{id}"))))
            .scalars("c", scores)
            .texts("state", TextColumn::repeat("matched", 3))
            .texts("empty", TextColumn::of(["", "é", ""], |s, t| s.push_str(t)));
        let sdk = DynamicArchetype::new("cbmot.Tracklet")
            .with_component::<Text>("id", ids.iter().map(|id| Text::from(format!("T{id}"))))
            .with_component::<Scalar>("c", scores.iter().map(|&c| Scalar::from(c)))
            .with_component::<Text>("state", ["matched"; 3].map(Text::from))
            .with_component::<Text>("empty", ["", "é", ""].map(Text::from));
        let (a, b) = (sorted(ours.as_serialized_batches()), sorted(sdk.as_serialized_batches()));
        assert_eq!(a.len(), 4);
        for ((da, xa), (db, xb)) in a.iter().zip(&b) {
            assert_eq!(da, db);
            assert_eq!(xa.data_type(), xb.data_type(), "{da}");
            // NaN != NaN: compare the bits through the Arrow data.
            assert_eq!(xa.to_data(), xb.to_data(), "{da}");
        }
    }

    fn same(ours: &dyn AsComponents, sdk: &dyn AsComponents) {
        let (a, b) = (sorted(ours.as_serialized_batches()), sorted(sdk.as_serialized_batches()));
        assert_eq!(a.len(), b.len());
        for ((da, xa), (db, xb)) in a.iter().zip(&b) {
            assert_eq!(da, db);
            assert_eq!(xa.to_data(), xb.to_data(), "{da}");
        }
    }

    #[test]
    fn geometry_is_what_the_archetypes_make() {
        let c = [[1.0, -2.5, 3.0], [0.0, 0.0, 1e-7], [4.0, 5.0, 6.0]];
        let h = [[0.5, 1.0, 2.0], [1.0, 1.0, 1.0], [3.0, 2.0, 1.0]];
        let q = [[0.0, 0.0, 0.0, 1.0], [0.1, 0.2, 0.3, 0.9], [0.0, 0.0, 1.0, 0.0]];
        let colors = [Rgba32::from_rgb(1, 2, 3), Rgba32::from_unmultiplied_rgba(200, 100, 50, 140), Rgba32::WHITE];
        let sdk = Boxes3D::from_centers_and_half_sizes(c, h)
            .with_quaternions(q.map(rerun::Quaternion::from_xyzw))
            .with_colors(colors)
            .with_class_ids([3u16, 0, 65535]);
        same(&boxes(c, h, q).colored(colors).classed([3, 0, 65535]), &sdk);
        same(&points(c).colored(colors), &Points3D::new(c).with_colors(colors));
        same(&arrows(h, c).colored(colors), &Arrows3D::from_vectors(h).with_origins(c).with_colors(colors));
        let ends = [[c[0], c[1]], [c[2], c[0]]];
        same(&lines(ends), &LineStrips3D::new(ends.iter().map(|e| e.to_vec())));
        // No instance: empty arrays, as the SDK's.
        let none: [[f32; 3]; 0] = [];
        same(&points(none), &Points3D::new(none));
        same(&lines([]), &LineStrips3D::new(Vec::<Vec<[f32; 3]>>::new()));
        same(
            &boxes(none, none, []),
            &Boxes3D::from_centers_and_half_sizes(none, none).with_quaternions(Vec::<rerun::Quaternion>::new()),
        );
    }

    #[test]
    fn labels_are_what_the_archetype_makes() {
        let labels = ["T1 c=0.50", "", "T22 c=1.00"];
        let sdk = Boxes3D::from_half_sizes([[1.0, 1.0, 1.0]; 3]).with_labels(labels);
        let ours = batch(TextColumn::of(labels, |s, l| s.push_str(l)), Boxes3D::descriptor_labels()).unwrap();
        let theirs = sdk.labels.unwrap();
        assert_eq!(ours.descriptor, theirs.descriptor);
        assert_eq!(ours.array.to_data(), theirs.array.to_data());
        // An empty column is an empty array, as the SDK's.
        let none = Boxes3D::from_half_sizes(Vec::<[f32; 3]>::new()).with_labels(Vec::<String>::new());
        let empty = batch(TextColumn::of(Vec::<&str>::new(), |s, l| s.push_str(l)), Boxes3D::descriptor_labels());
        assert_eq!(empty.unwrap().array.to_data(), none.labels.unwrap().array.to_data());
    }
}
