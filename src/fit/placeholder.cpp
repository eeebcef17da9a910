// Placeholder so the fit library has a translation unit until its sources land; delete it then.
namespace gonio::detail {
int fit_placeholder() { return 0; }
}  // namespace gonio::detail
