// The sRGB transfer function (IEC 61966-2-1), for textures in and previews out.
#pragma once

namespace relume {

// The sRGB transfer function's inverse: encoded [0,1] → linear [0,1].
float srgbToLinear(float encoded);
// The sRGB transfer function: linear [0,1] → encoded [0,1] (clamped).
float linearToSrgb(float linear);

}  // namespace relume
