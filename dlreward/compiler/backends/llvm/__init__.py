"""The LLVM back end of large monitors: the families of a monitor with `attach.LLVM_ATOMS`
atoms or more are lowered to LLVM IR (`emit`) and embedded in the numba module, which calls
them through llvmlite (`attach`)."""
