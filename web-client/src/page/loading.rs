//! What the page loads before a race (`load_track` in `app.js`): a track's `.glb` read
//! once for the simulation ([`Track`]) and once for the renderer ([`Scenery`]), and its
//! images decoded by the browser (PNG and JPEG alike: no image decoder in the module).

use crate::scenery::Scenery;
use sim_core::track::Track;
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::JsFuture;

/// A decoded image and whether it holds colour (sRGB).
pub type Picture = (web_sys::ImageBitmap, bool);

/// A track ready to race on and to draw.
#[wasm_bindgen]
pub struct LoadedTrack {
    pub(crate) name: String,
    /// The file's digest, as a replay names it.
    pub(crate) digest: u64,
    pub(crate) track: Track,
    pub(crate) scenery: Scenery,
    pub(crate) pictures: Vec<Option<Picture>>,
}

#[wasm_bindgen]
impl LoadedTrack {
    /// Images the browser could not decode (their materials go without them).
    pub fn undecoded(&self) -> u32 {
        self.pictures.iter().filter(|p| p.is_none()).count() as u32
    }
}

/// Reads the track `name` from its `.glb` bytes and decodes its images.
#[wasm_bindgen]
pub async fn load_track(name: String, glb: Vec<u8>) -> Result<LoadedTrack, JsError> {
    let (track, _) = sim_core::track::glb::read(&name, &glb).map_err(|e| JsError::new(&e))?;
    let scenery = crate::scenery::read(&name, &glb).map_err(|e| JsError::new(&e))?;
    for w in &scenery.warnings {
        web_sys::console::warn_1(&w.into());
    }
    let mut pictures = Vec::with_capacity(scenery.images.len());
    for image in &scenery.images {
        pictures.push(match decode(&image.bytes, &image.mime).await {
            Ok(bitmap) => Some((bitmap, image.srgb)),
            Err(e) => {
                web_sys::console::warn_1(
                    &format!("{name}: image {} not decoded: {e:?}", image.name).into(),
                );
                None
            }
        });
    }
    Ok(LoadedTrack {
        digest: sim_core::track::file_digest(&glb),
        name,
        track,
        scenery,
        pictures,
    })
}

/// The browser's decoding of `bytes` (of type `mime`), exactly as stored: no colour-space
/// conversion (normal maps are data) and no premultiplied alpha.
async fn decode(bytes: &[u8], mime: &str) -> Result<web_sys::ImageBitmap, JsValue> {
    let parts = js_sys::Array::of1(&js_sys::Uint8Array::from(bytes));
    let options = web_sys::BlobPropertyBag::new();
    options.set_type(mime);
    let blob = web_sys::Blob::new_with_u8_array_sequence_and_options(&parts, &options)?;
    let bitmap_options = web_sys::ImageBitmapOptions::new();
    bitmap_options.set_color_space_conversion(web_sys::ColorSpaceConversion::None);
    bitmap_options.set_premultiply_alpha(web_sys::PremultiplyAlpha::None);
    let window = web_sys::window().ok_or("no window")?;
    let promise =
        window.create_image_bitmap_with_blob_and_image_bitmap_options(&blob, &bitmap_options)?;
    Ok(JsFuture::from(promise).await?.unchecked_into())
}

/// Keeps car model `glb` (`/cars/NAME.glb`) as `name`: every car whose blueprint names it
/// is drawn from it from now on. Refused, with the reason, when it is not a car model.
#[wasm_bindgen]
pub fn load_car_model(name: &str, glb: &[u8]) -> Result<(), JsError> {
    crate::models::load(name, glb).map_err(|e| JsError::new(&e))
}
