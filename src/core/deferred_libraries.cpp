// Embree, FFTW, CHOLMOD, AMD and libtiff loaded on their first call instead of at start-up.
//
// Why: each is used by a few stages most runs never reach (Embree: render and schuller2014;
// CHOLMOD: schuller2014; FFTW: the DCT preconditioner; AMD, opened with the first adaptive mesh's
// or small grid's LDL^T, not by --version or a full-resolution grid; libtiff and its seven codec
// libraries: TIFF files only), yet as NEEDED libraries the
// dynamic loader maps and relocates them (and CHOLMOD's METIS, LAPACK and gfortran) before `main`
// in every run: 3.2 M of the 21 M instructions of `basrelief --version` (callgrind, an empty
// program linked with and without them). glibc has no lazy loading of NEEDED libraries, so the
// functions basrelief calls are defined here, hidden (not exported from libbasrelief), each
// forwarding to the library opened with dlopen on the first call. The call sites stay as the
// libraries' manuals write them (Eigen's CholmodSupport included). libbasrelief is linked with
// --no-undefined, so a function of these libraries called without a forwarder here fails the link,
// not a run.
//
// The libraries are opened by soname (set by CMake from the ones found at configure time), never
// closed, and each function pointer is looked up once: a missing library or symbol is an Error
// naming it, thrown from the call that needed it.

#include <dlfcn.h>

#include <cstdarg>
#include <mutex>
#include <string>

#include "basrelief/types.h"

#pragma GCC visibility push(hidden)
#include <amd.h>
#include <cholmod.h>
#include <embree3/rtcore.h>
#include <fftw3.h>
#include <tiffio.h>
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
#define BASRELIEF_AMD_FUNCTIONS(X) X(amd_defaults) X(amd_order)
// TIFFGetField, TIFFGetFieldDefaulted and TIFFSetField are variadic: they forward to the va_list
// forms, which libtiff's own variadic functions call.
#define BASRELIEF_TIFF_FUNCTIONS(X)                                                       \
  X(TIFFClientOpenExt) X(TIFFClose) X(TIFFComputeTile) X(TIFFVGetField)                   \
  X(TIFFVGetFieldDefaulted) X(TIFFVSetField) X(TIFFIsCODECConfigured) X(TIFFIsTiled)      \
  X(TIFFNumberOfStrips) X(TIFFOpenOptionsAlloc) X(TIFFOpenOptionsFree)                    \
  X(TIFFOpenOptionsSetErrorHandlerExtR) X(TIFFOpenOptionsSetMaxSingleMemAlloc)            \
  X(TIFFOpenOptionsSetWarningHandlerExtR) X(TIFFReadEncodedStrip) X(TIFFReadEncodedTile)  \
  X(TIFFTileSize64) X(TIFFWriteDirectory) X(TIFFWriteEncodedStrip)
// clang-format on

// One library: a struct of its function pointers, and `loader()`, which opens the library and
// looks them up on its first call. A failed load throws and is tried again by the next call (the
// static stays unset).
#define BASRELIEF_LIBRARY(loader, Api, soname_macro, purpose, FUNCTIONS) \
  struct Api {                                                           \
    FUNCTIONS(BASRELIEF_POINTER)                                         \
  };                                                                     \
  const Api& loader() {                                                  \
    static const Api loaded = [] {                                       \
      const char* soname = soname_macro;                                 \
      void* library = open_library(soname, purpose);                     \
      Api api;                                                           \
      FUNCTIONS(BASRELIEF_LOOK_UP)                                       \
      return api;                                                        \
    }();                                                                 \
    return loaded;                                                       \
  }

BASRELIEF_LIBRARY(embree, Embree, BASRELIEF_EMBREE_SONAME, "cast rays at the model (Embree)",
                  BASRELIEF_EMBREE_FUNCTIONS)
BASRELIEF_LIBRARY(fftw, Fftw, BASRELIEF_FFTW_SONAME, "transform the grid (FFTW)",
                  BASRELIEF_FFTW_FUNCTIONS)
BASRELIEF_LIBRARY(cholmod, Cholmod, BASRELIEF_CHOLMOD_SONAME,
                  "factorise the sparse system (CHOLMOD)", BASRELIEF_CHOLMOD_FUNCTIONS)
BASRELIEF_LIBRARY(amd, Amd, BASRELIEF_AMD_SONAME, "order the sparse system (AMD)",
                  BASRELIEF_AMD_FUNCTIONS)
BASRELIEF_LIBRARY(tiff, Tiff, BASRELIEF_TIFF_SONAME, "read or write TIFF (libtiff)",
                  BASRELIEF_TIFF_FUNCTIONS)
}  // namespace
}  // namespace basrelief::detail

using basrelief::detail::amd;
using basrelief::detail::cholmod;
using basrelief::detail::embree;
using basrelief::detail::fftw;
using basrelief::detail::tiff;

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

void amd_defaults(double control[]) { amd().amd_defaults(control); }
int amd_order(int n, const int ap[], const int ai[], int p[], double control[], double info[]) {
  return amd().amd_order(n, ap, ai, p, control, info);
}

TIFF* TIFFClientOpenExt(const char* name, const char* mode, thandle_t handle,
                        TIFFReadWriteProc read, TIFFReadWriteProc write, TIFFSeekProc seek,
                        TIFFCloseProc close, TIFFSizeProc size, TIFFMapFileProc map,
                        TIFFUnmapFileProc unmap, TIFFOpenOptions* options) {
  return tiff().TIFFClientOpenExt(name, mode, handle, read, write, seek, close, size, map, unmap,
                                  options);
}
void TIFFClose(TIFF* tif) { tiff().TIFFClose(tif); }
uint32_t TIFFComputeTile(TIFF* tif, uint32_t x, uint32_t y, uint32_t z, uint16_t s) {
  return tiff().TIFFComputeTile(tif, x, y, z, s);
}
int TIFFVGetField(TIFF* tif, uint32_t tag, va_list ap) {
  return tiff().TIFFVGetField(tif, tag, ap);
}
int TIFFVGetFieldDefaulted(TIFF* tif, uint32_t tag, va_list ap) {
  return tiff().TIFFVGetFieldDefaulted(tif, tag, ap);
}
int TIFFVSetField(TIFF* tif, uint32_t tag, va_list ap) {
  return tiff().TIFFVSetField(tif, tag, ap);
}
int TIFFGetField(TIFF* tif, uint32_t tag, ...) {
  va_list ap;
  va_start(ap, tag);
  const int got = tiff().TIFFVGetField(tif, tag, ap);
  va_end(ap);
  return got;
}
int TIFFGetFieldDefaulted(TIFF* tif, uint32_t tag, ...) {
  va_list ap;
  va_start(ap, tag);
  const int got = tiff().TIFFVGetFieldDefaulted(tif, tag, ap);
  va_end(ap);
  return got;
}
int TIFFSetField(TIFF* tif, uint32_t tag, ...) {
  va_list ap;
  va_start(ap, tag);
  const int set = tiff().TIFFVSetField(tif, tag, ap);
  va_end(ap);
  return set;
}
int TIFFIsCODECConfigured(uint16_t scheme) { return tiff().TIFFIsCODECConfigured(scheme); }
int TIFFIsTiled(TIFF* tif) { return tiff().TIFFIsTiled(tif); }
uint32_t TIFFNumberOfStrips(TIFF* tif) { return tiff().TIFFNumberOfStrips(tif); }
TIFFOpenOptions* TIFFOpenOptionsAlloc(void) { return tiff().TIFFOpenOptionsAlloc(); }
void TIFFOpenOptionsFree(TIFFOpenOptions* options) { tiff().TIFFOpenOptionsFree(options); }
void TIFFOpenOptionsSetErrorHandlerExtR(TIFFOpenOptions* options, TIFFErrorHandlerExtR handler,
                                        void* user_data) {
  tiff().TIFFOpenOptionsSetErrorHandlerExtR(options, handler, user_data);
}
void TIFFOpenOptionsSetMaxSingleMemAlloc(TIFFOpenOptions* options, tmsize_t bytes) {
  tiff().TIFFOpenOptionsSetMaxSingleMemAlloc(options, bytes);
}
void TIFFOpenOptionsSetWarningHandlerExtR(TIFFOpenOptions* options, TIFFErrorHandlerExtR handler,
                                          void* user_data) {
  tiff().TIFFOpenOptionsSetWarningHandlerExtR(options, handler, user_data);
}
tmsize_t TIFFReadEncodedStrip(TIFF* tif, uint32_t strip, void* buffer, tmsize_t size) {
  return tiff().TIFFReadEncodedStrip(tif, strip, buffer, size);
}
tmsize_t TIFFReadEncodedTile(TIFF* tif, uint32_t tile, void* buffer, tmsize_t size) {
  return tiff().TIFFReadEncodedTile(tif, tile, buffer, size);
}
uint64_t TIFFTileSize64(TIFF* tif) { return tiff().TIFFTileSize64(tif); }
int TIFFWriteDirectory(TIFF* tif) { return tiff().TIFFWriteDirectory(tif); }
tmsize_t TIFFWriteEncodedStrip(TIFF* tif, uint32_t strip, void* data, tmsize_t size) {
  return tiff().TIFFWriteEncodedStrip(tif, strip, data, size);
}

}  // extern "C"
#pragma GCC visibility pop
