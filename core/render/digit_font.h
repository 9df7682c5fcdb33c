// A tiny built-in 5x7 dot font for numeric labels in figures (colour-bar limits): the digits and ". - + e", no
// other characters (those are drawn as blanks). No font files, no text-rendering dependency.
#pragma once

#include <string_view>

#include "core/render/image.h"

namespace meshae {

inline constexpr int kDigitFontWidth = 5;   // dots per glyph, plus one dot of spacing between glyphs
inline constexpr int kDigitFontHeight = 7;

// Draws `text` with its top-left corner at (x, y), each dot a `scale` x `scale` square; clipped to the image.
void DrawText(Image& image, std::string_view text, int x, int y, int scale, Rgb color);

// Width in pixels of `text` as DrawText draws it.
int TextWidth(std::string_view text, int scale);

}  // namespace meshae
