#pragma once
/// \file export.h
/// What leaves basrelief: meshes in real units, closed printable solids, CAM heightmaps and a
/// shaded picture. Every writer takes a std::ostream (nothing is written to disk) or a path; the
/// path form writes the stream form to a temporary file that is renamed when complete, so a
/// failure never leaves a partial file.

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "basrelief/io.h"
#include "basrelief/render.h"
#include "basrelief/types.h"

namespace basrelief {

/// Moves the finished file `from` onto `to` in one step: a reader of `to` sees the old file or
/// the new one, never neither. A regular file at `to` is exchanged with `from` (renameat2's
/// RENAME_EXCHANGE) and then unlinked: a plain rename over it makes ext4 write the new file's data
/// out before the rename returns (its auto_da_alloc), which cost a 1.4 GB STL 1.5-5 s (4096 px,
/// full resolution). The data reaches the disk later, as the system flushes (nothing is synced).
/// \throw IOError when `from` cannot be moved there (`to` a folder, another file system...).
void replace_file(const std::string& from, const std::string& to);

/// Output units. Zero means "leave as is".
struct OutputScale {
  /// Rescale z so the highest point is at this height (in mm when width_mm is set, else pixels).
  double height = 0;
  /// Scale x, y and z uniformly so the mesh's x extent is this many millimetres.
  double width_mm = 0;
};

/// Where a written mesh's coordinates start.
enum class Origin {
  /// The image's frame (the default): pixel (col, row)'s centre at x = (col + 0.5) s,
  /// y = (height - row - 0.5) s, z = 0 on the background (a solid's bottom below it).
  Image,
  Bottom,  ///< x and y from 0 (the mesh's bounding box), z = 0 at the lowest point (a solid's
           ///< bottom).
  Top,     ///< x and y from 0, z = 0 at the highest point (the top of the stock, CAM), z <= 0.
  Center,  ///< x and y from 0, z = 0 halfway between the lowest and highest points.
};

/// "image", "bottom", "top" or "center".
const char* origin_name(Origin origin);

/// The translation that puts `mesh` at `origin` (added to every vertex): zero for Image.
/// 	hrow InvalidInputError for a mesh without vertices (unless Image).
Eigen::Vector3d origin_offset(const ReliefMesh& mesh, Origin origin);

/// Applies `scale` to a relief (in pixel units). Returns the uniform factor applied to x and y.
/// \throw InvalidInputError for a non-positive size, or a target height on a flat relief.
double apply_output_scale(ReliefMesh& relief, const OutputScale& scale);

/// The factor apply_output_scale gives heights, for a relief whose highest point is `top` and
/// whose x extent is `x_extent` (pixels), known before the relief is: 1 when nothing is asked.
double output_z_scale(const OutputScale& scale, double top, double x_extent);

/// Closes a height-field relief into a solid: walls down from every boundary edge and a flat
/// bottom (a constrained Delaunay triangulation of the outline) at min(z) - base. The result is
/// closed, edge-manifold and consistently oriented outward.
/// \throw InvalidInputError if base <= 0 or the relief is not a height field with a boundary.
ReliefMesh make_solid(const ReliefMesh& relief, double base);

/// Mesh file formats: binary STL, binary little-endian PLY, text OBJ, and 3MF (the zipped XML
/// package slicers prefer: one mesh object, one build item, unit millimetre, so the coordinates
/// are taken as millimetres).
enum class MeshFormat { Stl, Ply, Obj, ThreeMf };

/// True for the formats slicers read as millimetres (STL and 3MF): a front end writes them in
/// millimetres unless told otherwise, and PLY and OBJ in pixels.
bool is_millimetre_format(MeshFormat format);

/// The width a relief written in millimetres gets when none is asked for: slicers read STL and
/// 3MF coordinates as millimetres, and a 1024 px image taken 1:1 is a 1 m plaque no printer
/// takes. 100 mm fits every common bed and is a usual plaque size.
inline constexpr double kDefaultWidthMm = 100;

/// The mesh format of a path's extension (.stl, .ply, .obj, .3mf, any case).
/// \throw InvalidInputError for another extension.
MeshFormat mesh_format_of(const std::string& path);

/// True when write_mesh knows the extension of `path`.
bool is_mesh_extension(const std::string& path);

/// Writes a mesh to a stream (opened in binary mode for STL and PLY). OBJ coordinates are
/// written in the shortest form that reads back as the same double. Returns the bytes written.
/// \throw InvalidInputError for triangle indices outside the vertices; IOError if the stream fails.
std::size_t write_mesh(std::ostream& out, const ReliefMesh& mesh, MeshFormat format);

/// The same to a file, the format chosen by the extension. Returns the bytes written.
/// \throw InvalidInputError for another extension; IOError on failure.
std::size_t write_mesh(const std::string& path, const ReliefMesh& mesh);

/// What a heightmap's grey levels mean in the output's units, written into the PNG (tEXt chunks
/// "basrelief:units", "basrelief:z_black", "basrelief:z_white" and a "Comment") so a CAM program
/// can be set up without guessing: z_white = the white level (pixels) times z_scale.
struct HeightmapUnits {
  double z_scale = 1;        ///< Output height units per pixel of height.
  std::string units = "px";  ///< "mm" or "px".
  /// The height of black in the written mesh's frame (its origin's z offset): z_black = z_offset,
  /// z_white = white level times z_scale + z_offset.
  double z_offset = 0;
};

/// Writes a 16-bit greyscale PNG heightmap of a width x height image: each pixel is the height at
/// its centre, black = 0, white = the highest point (values below 0 clamp to black). The relief
/// must be in pixel units. Returns the highest height (the white level).
/// \throw InvalidInputError for a size below 1 x 1; IOError if the stream fails.
double write_heightmap(std::ostream& out, const ReliefMesh& relief, int width, int height,
                       const HeightmapUnits& units = {});

/// The same to a file. \throw InvalidInputError unless the path ends in .png; IOError on failure.
double write_heightmap(const std::string& path, const ReliefMesh& relief, int width, int height,
                       const HeightmapUnits& units = {});

/// A shaded PNG picture of any mesh from a view (ray cast, see render_model): grey Lambertian
/// shading lit from the viewer's upper left, white background.
/// \throw InvalidInputError for an empty mesh or a bad view; IOError if the stream fails.
void write_mesh_preview(std::ostream& out, const ReliefMesh& mesh, const RenderOptions& view);

/// The same to a .png file. \throw InvalidInputError for another extension; IOError on failure.
void write_mesh_preview(const std::string& path, const ReliefMesh& mesh, const RenderOptions& view);

/// The planar mesh drawn over the normal image (as in the paper's Fig. 3), enlarged up to 4 times
/// (at most 2048 pixels a side): edges between object vertices dark, the rest light. PNG.
/// \throw InvalidInputError when the image's or the mesh's arrays do not match their sizes.
void write_triangulation_picture(std::ostream& out, const NormalImage& image,
                                 const PlanarMesh& mesh);
/// The same to a .png file.
void write_triangulation_picture(const std::string& path, const NormalImage& image,
                                 const PlanarMesh& mesh);

/// A per-pixel mask (width * height flags, 1 = set) as a black-on-white PNG, e.g. feature lines.
/// \throw InvalidInputError when the mask does not hold width * height values.
void write_mask_picture(std::ostream& out, int width, int height,
                        const std::vector<std::uint8_t>& mask);
/// The same to a .png file.
void write_mask_picture(const std::string& path, int width, int height,
                        const std::vector<std::uint8_t>& mask);

/// A per-pixel scalar field in [0, 1] (e.g. the density rho) as a greyscale PNG, 1 = black.
/// \throw InvalidInputError when values does not hold width * height values.
void write_field_picture(std::ostream& out, int width, int height,
                         const std::vector<float>& values);
/// The same to a .png file.
void write_field_picture(const std::string& path, int width, int height,
                         const std::vector<float>& values);

/// A depth image: Exr keeps the float values (one channel, Y) and writes NaN on the background;
/// Png stores them as 16 bits, 0 = background, 1 = the object's farthest point, 65535 = its
/// nearest (load_depth_image finds the background of either).
/// \throw InvalidInputError for Tiff or arrays that do not hold width * height values.
void write_depth_image(std::ostream& out, int width, int height, const std::vector<float>& depth,
                       const std::vector<std::uint8_t>& mask, ImageFormat format);
/// The same to a .png or .exr file.
void write_depth_image(const std::string& path, int width, int height,
                       const std::vector<float>& depth, const std::vector<std::uint8_t>& mask);

/// Writes text (a report) through a temporary file. \throw IOError on failure.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace basrelief
