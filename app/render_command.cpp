// `basrelief render` (a model's normal image) and `basrelief preview` (a shaded picture).

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/render.h"
#include "cli.h"
#include "output_files.h"

namespace basrelief::cli {

namespace br = basrelief;

namespace {

struct RenderCommand {
  std::string input, output, depth, mask;
  int bits = 16;
  bool quiet = false;
  ViewOptions view;
};

struct PreviewCommand {
  std::string input, output;
  bool oblique = false;
  ViewOptions view;
};

int run_preview(const PreviewCommand& cmd) {
  if (lower_ext(cmd.output) != ".png")
    throw br::InvalidInputError("output '" + cmd.output + "' must end in .png");
  require_writable(cmd.output, "preview");
  br::RenderOptions options = render_options(cmd.view);
  if (cmd.oblique && !options.use_angles) options = br::relief_preview_view(true, cmd.view.size);
  options.flat = true;
  OutputFiles files({cmd.input});
  files.declare(cmd.output, "preview");
  files.remove_stale();
  const br::ReliefMesh mesh = br::read_mesh(cmd.input);
  files.write(cmd.output, [&](std::ostream& out) { br::write_mesh_preview(out, mesh, options); });
  files.commit();
  return 0;
}

int run_render(const RenderCommand& cmd) {
  const std::string ext = lower_ext(cmd.output);
  if (ext != ".png" && ext != ".exr" && ext != ".tif" && ext != ".tiff")
    throw br::InvalidInputError("output '" + cmd.output + "' must end in .png, .tif or .exr");
  require_writable(cmd.output, "normal image");
  if (!cmd.depth.empty()) {
    const std::string d = lower_ext(cmd.depth);
    if (d != ".png" && d != ".exr")
      throw br::InvalidInputError("--depth '" + cmd.depth + "' must end in .png or .exr");
    require_writable(cmd.depth, "depth image");
  }
  if (!cmd.mask.empty()) {
    if (lower_ext(cmd.mask) != ".png")
      throw br::InvalidInputError("--mask '" + cmd.mask + "' must end in .png");
    require_writable(cmd.mask, "mask");
  }
  if (cmd.bits != 8 && cmd.bits != 16) throw br::InvalidInputError("--bits must be 8 or 16");
  OutputFiles files({cmd.input});
  files.declare(cmd.output, "normal image");
  if (!cmd.depth.empty()) files.declare(cmd.depth, "depth image");
  if (!cmd.mask.empty()) files.declare(cmd.mask, "mask");
  files.remove_stale();
  Progress progress(cmd.quiet);
  progress.begin("read");
  const br::ReliefMesh model = br::read_mesh(cmd.input);
  progress.end();
  progress.begin("render");
  const br::RenderedModel rendered = br::render_model(model, render_options(cmd.view));
  progress.end();
  if (std::count(rendered.image.foreground.begin(), rendered.image.foreground.end(), 1) == 0)
    throw br::InvalidInputError("the model is not in view");
  const br::NormalImage& image = rendered.image;
  files.write(cmd.output, [&](std::ostream& out) {
    br::save_normal_image(out, image, br::image_format_of(cmd.output), cmd.bits);
  });
  if (!cmd.depth.empty())
    files.write(cmd.depth, [&](std::ostream& out) {
      br::write_depth_image(out, image.width, image.height, br::depth_image_of(rendered).heights,
                            image.foreground, br::image_format_of(cmd.depth));
    });
  if (!cmd.mask.empty()) {
    std::vector<std::uint8_t> background(image.foreground.size());
    for (std::size_t i = 0; i < background.size(); ++i) background[i] = !image.foreground[i];
    // write_mask_picture draws set pixels black: the object comes out white.
    files.write(cmd.mask, [&](std::ostream& out) {
      br::write_mask_picture(out, image.width, image.height, background);
    });
  }
  files.commit();
  return 0;
}

}  // namespace

Command add_render_command(CLI::App& app) {
  auto cmd_ptr = std::make_shared<RenderCommand>();
  RenderCommand& render_cmd = *cmd_ptr;
  CLI::App* render = app.add_subcommand("render", "Render a 3D model's camera-space normal image");
  render->add_option("MODEL", render_cmd.input, "Model: OBJ, PLY, STL, OFF, glTF/GLB")->required();
  render
      ->add_option("-o,--output", render_cmd.output, "Normal image: .png (8/16-bit), .tif or .exr")
      ->required();
  render->add_option("--depth", render_cmd.depth,
                     "Also write depth: .png (16-bit: 0 = background, 1 = farthest, 65535 = "
                     "nearest) or .exr (float, in pixels; NaN = background)");
  render->add_option("--mask", render_cmd.mask,
                     "Also write the silhouette mask as a PNG (object white)");
  render->add_option("--bits", render_cmd.bits, "Bits per channel of a PNG normal image")
      ->capture_default_str();
  render->add_flag("-q,--quiet", render_cmd.quiet, "No progress on stderr");
  add_view_options(render, render_cmd.view);
  return {render, [cmd_ptr] { return run_render(*cmd_ptr); }};
}

Command add_preview_command(CLI::App& app) {
  auto cmd_ptr = std::make_shared<PreviewCommand>();
  PreviewCommand& preview_cmd = *cmd_ptr;
  CLI::App* preview =
      app.add_subcommand("preview", "Shaded picture of a mesh (a relief, or any model)");
  preview->add_option("MESH", preview_cmd.input, "Mesh: OBJ, PLY, STL, OFF, glTF/GLB")->required();
  preview->add_option("-o,--output", preview_cmd.output, "Picture: .png")->required();
  preview->add_flag("--oblique", preview_cmd.oblique,
                    "From below-left at 50 degrees, so the height shows");
  add_view_options(preview, preview_cmd.view);
  return {preview, [cmd_ptr] { return run_preview(*cmd_ptr); }};
}

}  // namespace basrelief::cli
