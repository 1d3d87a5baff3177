// Embree, FFTW and CHOLMOD loaded on their first call instead of at start-up.
//
// Why: each is used by a few stages most runs never reach (Embree: render and schuller2014;
// CHOLMOD: schuller2014; FFTW: the DCT preconditioner), yet as NEEDED libraries the dynamic
// loader maps and relocates them (and CHOLMOD's METIS, LAPACK and gfortran) before `main` in
// every run: 3.2 M of the 21 M instructions of `basrelief --version` (callgrind, an empty program
// linked with and without them). glibc has no lazy loading of NEEDED libraries, so the functions
// basrelief calls are defined here, hidden (not exported from libbasrelief), each forwarding to the
// library opened with dlopen on the first call. The call sites stay as the libraries' manuals
// write them (Eigen's CholmodSupport included). libbasrelief is linked with --no-undefined, so a
// function of these libraries called without a forwarder here fails the link, not a run.
//
// The libraries are opened by soname (set by CMake from the ones found at configure time), never
// closed, and each function pointer is looked up once: a missing library or symbol is an Error
// naming it, thrown from the call that needed it.

#include <dlfcn.h>

#include <mutex>
#include <string>

#include "basrelief/types.h"

#pragma GCC visibility push(hidden)
#include <cholmod.h>
#include <embree3/rtcore.h>
#include <fftw3.h>
#pragma GCC visibility pop

namespace basrelief::detail {
namespace {

void* open_library(const char* soname, const char* purpose) {
  void* library = ::dlopen(soname, RTLD_NOW | RTLD_LOCAL);
  if (!library)
    throw Error(std::string("cannot ") + purpose + ": " + soname + " is not installed (" +
                ::dlerror() + ")");
  return library;
}

template <class Function>
Function* symbol(void* library, const char* soname, const char* name) {
  void* address = ::dlsym(library, name);
  if (!address) throw Error(std::string(soname) + " lacks " + name);
  return reinterpret_cast<Function*>(address);
}

#define BASRELIEF_POINTER(name) decltype(::name)* name = nullptr;
#define BASRELIEF_LOOK_UP(name) api.name = symbol<decltype(::name)>(library, soname, #name);

// clang-format off
#define BASRELIEF_EMBREE_FUNCTIONS(X)                                                     \
  X(rtcNewDevice) X(rtcReleaseDevice) X(rtcGetDeviceError) X(rtcNewScene)                 \
  X(rtcReleaseScene) X(rtcCommitScene) X(rtcNewGeometry) X(rtcReleaseGeometry)            \
  X(rtcSetNewGeometryBuffer) X(rtcCommitGeometry) X(rtcAttachGeometry) X(rtcIntersect1)
#define BASRELIEF_FFTW_FUNCTIONS(X)                                                       \
  X(fftw_alloc_real) X(fftw_free) X(fftw_plan_r2r_2d) X(fftw_execute) X(fftw_destroy_plan)
#define BASRELIEF_CHOLMOD_FUNCTIONS(X)                                                    \
  X(cholmod_start) X(cholmod_finish) X(cholmod_analyze) X(cholmod_factorize_p)            \
  X(cholmod_solve) X(cholmod_free_factor) X(cholmod_free_dense)
// clang-format on

struct Embree {
  BASRELIEF_EMBREE_FUNCTIONS(BASRELIEF_POINTER)
};
struct Fftw {
  BASRELIEF_FFTW_FUNCTIONS(BASRELIEF_POINTER)
};
struct Cholmod {
  BASRELIEF_CHOLMOD_FUNCTIONS(BASRELIEF_POINTER)
};

// A failed load throws and is tried again by the next call (the statics stay unset).
const Embree& embree() {
  static const Embree loaded = [] {
    const char* soname = BASRELIEF_EMBREE_SONAME;
    void* library = open_library(soname, "cast rays at the model (Embree)");
    Embree api;
    BASRELIEF_EMBREE_FUNCTIONS(BASRELIEF_LOOK_UP)
    return api;
  }();
  return loaded;
}

const Fftw& fftw() {
  static const Fftw loaded = [] {
    const char* soname = BASRELIEF_FFTW_SONAME;
    void* library = open_library(soname, "transform the grid (FFTW)");
    Fftw api;
    BASRELIEF_FFTW_FUNCTIONS(BASRELIEF_LOOK_UP)
    return api;
  }();
  return loaded;
}

const Cholmod& cholmod() {
  static const Cholmod loaded = [] {
    const char* soname = BASRELIEF_CHOLMOD_SONAME;
    void* library = open_library(soname, "factorise the sparse system (CHOLMOD)");
    Cholmod api;
    BASRELIEF_CHOLMOD_FUNCTIONS(BASRELIEF_LOOK_UP)
    return api;
  }();
  return loaded;
}

}  // namespace
}  // namespace basrelief::detail

using basrelief::detail::cholmod;
using basrelief::detail::embree;
using basrelief::detail::fftw;

#pragma GCC visibility push(hidden)
extern "C" {

RTCDevice rtcNewDevice(const char* config) { return embree().rtcNewDevice(config); }
void rtcReleaseDevice(RTCDevice device) { embree().rtcReleaseDevice(device); }
RTCError rtcGetDeviceError(RTCDevice device) { return embree().rtcGetDeviceError(device); }
RTCScene rtcNewScene(RTCDevice device) { return embree().rtcNewScene(device); }
void rtcReleaseScene(RTCScene scene) { embree().rtcReleaseScene(scene); }
void rtcCommitScene(RTCScene scene) { embree().rtcCommitScene(scene); }
RTCGeometry rtcNewGeometry(RTCDevice device, RTCGeometryType type) {
  return embree().rtcNewGeometry(device, type);
}
void rtcReleaseGeometry(RTCGeometry geometry) { embree().rtcReleaseGeometry(geometry); }
void* rtcSetNewGeometryBuffer(RTCGeometry geometry, RTCBufferType type, unsigned slot,
                              RTCFormat format, size_t byte_stride, size_t item_count) {
  return embree().rtcSetNewGeometryBuffer(geometry, type, slot, format, byte_stride, item_count);
}
void rtcCommitGeometry(RTCGeometry geometry) { embree().rtcCommitGeometry(geometry); }
unsigned rtcAttachGeometry(RTCScene scene, RTCGeometry geometry) {
  return embree().rtcAttachGeometry(scene, geometry);
}
void rtcIntersect1(RTCScene scene, RTCIntersectContext* context, RTCRayHit* ray_hit) {
  embree().rtcIntersect1(scene, context, ray_hit);
}

double* fftw_alloc_real(size_t n) { return fftw().fftw_alloc_real(n); }
void fftw_free(void* p) { fftw().fftw_free(p); }
fftw_plan fftw_plan_r2r_2d(int n0, int n1, double* in, double* out, fftw_r2r_kind kind0,
                           fftw_r2r_kind kind1, unsigned flags) {
  return fftw().fftw_plan_r2r_2d(n0, n1, in, out, kind0, kind1, flags);
}
void fftw_execute(const fftw_plan plan) { fftw().fftw_execute(plan); }
void fftw_destroy_plan(fftw_plan plan) { fftw().fftw_destroy_plan(plan); }

int cholmod_start(cholmod_common* common) { return cholmod().cholmod_start(common); }
int cholmod_finish(cholmod_common* common) { return cholmod().cholmod_finish(common); }
cholmod_factor* cholmod_analyze(cholmod_sparse* a, cholmod_common* common) {
  return cholmod().cholmod_analyze(a, common);
}
int cholmod_factorize_p(cholmod_sparse* a, double beta[2], int* fset, size_t fsize,
                        cholmod_factor* l, cholmod_common* common) {
  return cholmod().cholmod_factorize_p(a, beta, fset, fsize, l, common);
}
cholmod_dense* cholmod_solve(int sys, cholmod_factor* l, cholmod_dense* b, cholmod_common* common) {
  return cholmod().cholmod_solve(sys, l, b, common);
}
int cholmod_free_factor(cholmod_factor** l, cholmod_common* common) {
  return cholmod().cholmod_free_factor(l, common);
}
int cholmod_free_dense(cholmod_dense** x, cholmod_common* common) {
  return cholmod().cholmod_free_dense(x, common);
}

}  // extern "C"
#pragma GCC visibility pop
