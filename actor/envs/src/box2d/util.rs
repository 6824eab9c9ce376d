//! Small helpers over `wrapped2d` (Box2D 2.3.1) shared by the Box2D environments: an
//! allocation-free closest-hit ray cast with pybox2d's callback semantics, and the float64 ->
//! float32 conversion pybox2d applies where Python values enter Box2D.

use wrapped2d::b2;
use wrapped2d::dynamics::fixture::ffi as fixture_ffi;
use wrapped2d::dynamics::world::callbacks::ffi as callback_ffi;
use wrapped2d::dynamics::world::ffi as world_ffi;
use wrapped2d::user_data::UserDataTypes;
use wrapped2d::wrap::Wrapped;

/// A point given as Python floats, rounded to float32 as pybox2d does when it builds a `b2Vec2`.
#[inline]
pub fn vec2(x: f64, y: f64) -> b2::Vec2 {
    b2::Vec2 { x: x as f32, y: y as f32 }
}

/// What the ray-cast callback writes: pybox2d's usual "closest hit" callback state.
struct Hit {
    category_mask: u16,
    fraction: f32,
    point: b2::Vec2,
}

/// The callback Box2D calls for each fixture a ray crosses, in broad-phase tree order. Like the
/// Python callbacks in Gymnasium: fixtures whose category bits miss the mask are filtered out
/// (return -1: ignore and continue); any other hit is recorded and clips the ray (return the
/// fraction), so what remains at the end is the closest hit.
unsafe extern "C" fn report_fixture(
    object: callback_ffi::Any,
    fixture: *mut callback_ffi::Fixture,
    point: *const b2::Vec2,
    _normal: *const b2::Vec2,
    fraction: f32,
) -> f32 {
    // SAFETY: `object` is the `Hit` bound by `ClosestRayCast::cast` for the duration of the
    // cast; `fixture` and `point` come from Box2D and are valid during the call.
    let hit = &mut *(object as *mut Hit);
    let filter = &*fixture_ffi::Fixture_get_filter_data(fixture);
    if filter.category_bits & hit.category_mask == 0 {
        return -1.0;
    }
    hit.point = *point;
    hit.fraction = fraction;
    fraction
}

/// `world.RayCast(callback, p1, p2)` with a closest-hit callback, reusing one C++ callback
/// object (wrapped2d's `World::ray_cast` allocates one per call).
pub struct ClosestRayCast {
    link: *mut callback_ffi::RayCastCallbackLink,
}

impl ClosestRayCast {
    pub fn new() -> Self {
        // SAFETY: plain allocation of the C++ callback shim; freed in Drop.
        ClosestRayCast { link: unsafe { callback_ffi::RayCastCallbackLink_alloc() } }
    }

    /// Casts p1 -> p2 and returns (fraction, point) of the closest hit on a fixture whose
    /// category bits intersect `category_mask`, or (1.0, p2) when nothing is hit.
    pub fn cast<U: UserDataTypes>(
        &mut self,
        world: &b2::World<U>,
        p1: b2::Vec2,
        p2: b2::Vec2,
        category_mask: u16,
    ) -> (f32, b2::Vec2) {
        let mut hit = Hit { category_mask, fraction: 1.0, point: p2 };
        // SAFETY: the link is alive (owned by self), `hit` outlives the cast, and the world
        // pointer is valid for the borrow of `world`. Box2D does not keep the callback.
        unsafe {
            callback_ffi::RayCastCallbackLink_bind(
                self.link,
                &mut hit as *mut Hit as callback_ffi::Any,
                report_fixture,
            );
            world_ffi::World_ray_cast(
                world.ptr(),
                callback_ffi::RayCastCallbackLink_as_base(self.link),
                &p1,
                &p2,
            );
        }
        (hit.fraction, hit.point)
    }
}

impl Default for ClosestRayCast {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for ClosestRayCast {
    fn drop(&mut self) {
        // SAFETY: allocated in `new`, dropped once.
        unsafe { callback_ffi::RayCastCallbackLink_drop(self.link) }
    }
}

// SAFETY: the C++ callback object has no thread affinity and is only used through `&mut self`.
unsafe impl Send for ClosestRayCast {}
