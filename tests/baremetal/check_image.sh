#!/usr/bin/env bash
# Check a linked bare-metal image for heap and exception machinery.
#
#   tests/baremetal/check_image.sh IMAGE.elf
#
# Fails (exit 1) naming every offending symbol if the image's symbol table
# (arm-none-eabi-nm, defined or undefined) contains any of:
#   heap:        malloc free calloc realloc memalign aligned_alloc posix_memalign
#                valloc pvalloc, newlib's reentrant _malloc_r _free_r _calloc_r
#                _realloc_r _memalign_r, _sbrk sbrk _sbrk_r
#   C++ heap:    operator new / new[] / delete / delete[], every variant
#                (sized, aligned, nothrow: mangled _Znwj _Znaj _ZdlPv _ZdaPv ...)
#   exceptions:  __cxa_throw __cxa_rethrow __cxa_allocate_exception
#                __cxa_free_exception __cxa_begin_catch __cxa_end_catch
#                __gxx_personality_v0 (and _sj0/_seh0), _Unwind_*, __gnu_Unwind_*,
#                the EHABI personality routines __aeabi_unwind_cpp_pr0/1/2
# Prints the image size (text, data, bss) either way.  Exit 2: usage or tools.
# Environment: NM, SIZE override arm-none-eabi-nm / arm-none-eabi-size.
set -euo pipefail

if [[ $# -ne 1 ]]; then
    echo "usage: $0 IMAGE.elf" >&2
    exit 2
fi
image=$1
NM=${NM:-arm-none-eabi-nm}
SIZE=${SIZE:-arm-none-eabi-size}
for tool in "$NM" "$SIZE"; do
    command -v "$tool" >/dev/null || { echo "check_image: $tool not found" >&2; exit 2; }
done
[[ -f $image ]] || { echo "check_image: no such file: $image" >&2; exit 2; }

"$SIZE" "$image"

# Symbol names only (the last field: nm prints "addr type name" or "type name").
if ! syms=$("$NM" "$image" | awk '{print $NF}'); then
    echo "check_image: $NM failed on $image" >&2
    exit 2
fi
if [[ -z $syms ]]; then
    echo "check_image: $image has no symbols (stripped?): cannot check it" >&2
    exit 2
fi

exact='malloc|free|calloc|realloc|memalign|aligned_alloc|posix_memalign|valloc|pvalloc'
exact+='|_malloc_r|_free_r|_calloc_r|_realloc_r|_memalign_r|_sbrk|sbrk|_sbrk_r'
exact+='|__cxa_throw|__cxa_rethrow|__cxa_allocate_exception|__cxa_free_exception'
exact+='|__cxa_begin_catch|__cxa_end_catch|__gxx_personality_v0|__gxx_personality_sj0|__gxx_personality_seh0'
exact+='|__aeabi_unwind_cpp_pr0|__aeabi_unwind_cpp_pr1|__aeabi_unwind_cpp_pr2'
# global operator new/new[] (_Znw*, _Zna*) and delete/delete[] (_Zdl*, _Zda*);
# a class's own operator delete is nested (_ZN...dlE...) and does not match.
prefix='_Znw|_Zna|_Zdl|_Zda|_Unwind_|__gnu_Unwind_'
bad=$(grep -E "^(($exact)|($prefix).*)\$" <<<"$syms" | sort -u || true)

if [[ -n $bad ]]; then
    echo "check_image: FAIL: $image contains forbidden symbols (heap or exception machinery):"
    while read -r s; do
        d=$(c++filt "$s" 2>/dev/null || echo "$s")
        if [[ $d != "$s" ]]; then echo "  $s  ($d)"; else echo "  $s"; fi
    done <<<"$bad"
    exit 1
fi
echo "check_image: OK: $image has no heap, operator new/delete or exception/unwinder symbols ($(wc -l <<<"$syms") symbols checked)"
