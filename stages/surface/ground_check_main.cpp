// ground-check: the geometric ground classification against a mesh's own ground labels
// (CityJSON TINRelief / ground semantics, OBJ objects named like terrain), on the mesh as the
// surface stage cleans it (issue 13, docs/surface.md "Ground without labels").
//   ground-check --mesh FILE [--up_axis auto] [--scale 1]
// Prints one line: faces, labelled, tagged, agree (share of faces), agree_area (share of area),
// precision and recall of the tags against the labels, upward-facing labelled faces.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "common/stage_main.h"
#include "stages/surface/ground_classification.h"
#include "stages/surface/surface_stage.h"

int main(int argc, char** argv) {
  using namespace viewtour;
  Options o("ground-check");
  o.AddInput("mesh", "input mesh with ground labels");
  o.AddString("up_axis", "auto", {"auto", "z", "y"}, "source up axis");
  o.AddDouble("scale", 1.0, 1e-6, 1e6, "scale factor after the file's own units");
  AddCommonOptions(o);
  StageInfo info{"ground-check", "0.1.0", "geometric ground tags against the mesh's labels"};
  return StageMain(argc, argv, info, o, [](const Options& opt) {
    SurfaceOptions s;
    s.sample_spacing_m = 1000;  // the samples are not looked at
    s.up_axis = opt.GetString("up_axis");
    s.scale = opt.GetDouble("scale");
    s.ground_source = "labels";
    s.normal_radius = 0;
    s.drop_enclosed = s.drop_buried = false;
    SurfaceData d = RunSurface(s, opt.GetString("mesh"));
    GroundClassResult gc = ClassifyGround(d.vertices, d.faces);
    const size_t nf = d.num_faces();
    uint64_t labelled = 0, both = 0, agree = 0, missed_steep = 0;
    double missed_area = 0, extra_area = 0;
    double area = 0, area_agree = 0;
    for (size_t f = 0; f < nf; ++f) {
      const double* a = &d.vertices[3 * d.faces[3 * f]];
      const double* b = &d.vertices[3 * d.faces[3 * f + 1]];
      const double* c = &d.vertices[3 * d.faces[3 * f + 2]];
      double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
      double fa = 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      bool label = d.face_ground[f] != 0, tag = gc.ground[f] != 0;
      labelled += label;
      both += label && tag;
      agree += label == tag;
      area += fa;
      if (label == tag) area_agree += fa;
      if (label && !tag) missed_area += fa, missed_steep += n[2] < std::cos(40 * M_PI / 180) * 2 * fa;
      if (!label && tag) extra_area += fa;
    }
    if (std::getenv("GROUND_CHECK_LIST")) {  // faces where tags and labels differ: centroid, height
      for (size_t f = 0; f < nf; ++f) {
        if (d.face_ground[f] == gc.ground[f]) continue;
        double c[3] = {0, 0, 0};
        for (int k = 0; k < 3; ++k)
          for (int a = 0; a < 3; ++a) c[a] += d.vertices[3 * d.faces[3 * f + k] + a] / 3;
        std::printf("%s %zu at %.1f %.1f %.2f height %.2f\n", d.face_ground[f] ? "missed" : "extra", f,
                    c[0], c[1], c[2], gc.height[f]);
      }
    }
    std::printf("faces %zu labelled %llu tagged %llu agree %.4f agree_area %.4f precision %.4f "
                "recall %.4f missed_m2 %.0f (steep faces %llu) extra_m2 %.0f cell_m %.2f\n",
                nf, (unsigned long long)labelled, (unsigned long long)gc.tagged,
                nf ? double(agree) / nf : 1.0, area > 0 ? area_agree / area : 1.0,
                gc.tagged ? double(both) / gc.tagged : 1.0, labelled ? double(both) / labelled : 1.0,
                missed_area, (unsigned long long)missed_steep, extra_area, gc.cell_m);
  });
}
