meshae_core_module(distributed DEPS meshae::nn meshae::common meshae::torch)
# ProcessGroupGloo.hpp declares its class only with this defined (Debian's LibTorch is built with Gloo); its headers
# include Gloo's own (libgloo-dev).
target_compile_definitions(meshae_distributed PRIVATE USE_C10D_GLOO)
