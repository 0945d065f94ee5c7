/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * Build _marey for glibc 2.28 (manylinux_2_28, the floor of Blender's own Linux builds:
 * RHEL/Rocky 8) on a newer glibc. Force-included into every translation unit by setup.py
 * (`-include`) on Linux x86-64 only; nothing else includes it.
 *
 * Why: glibc 2.29 gave exp, log, pow, exp2 and log2 new implementations under new symbol
 * versions (GLIBC_2.29: the old ones kept SVID error handling via _LIB_VERSION/matherr), so a
 * module linked on Debian 12 (glibc 2.36) needs GLIBC_2.29 and fails to load on 2.28 with
 * "version `GLIBC_2.29' not found". The old versions (GLIBC_2.2.5, x86-64's base version) still
 * exist in every glibc and compute the same values (the same correctly-rounded-in-practice
 * code paths since 2.28; only errno/matherr behaviour on domain errors differs, and the core
 * never reads errno: it checks its inputs and results itself). `.symver` binds our references
 * to them. The list is every libm/libc symbol of a newer version than 2.28 that the module could
 * reference; tests/core/test_portable_binary.py fails on any GLIBC_ version above 2.28, so a new
 * one shows up there and gets its line here.
 */
#ifndef MAREY_GLIBC_2_28_H
#define MAREY_GLIBC_2_28_H

#if defined(__linux__) && defined(__x86_64__) && defined(__GNUC__) && !defined(__ASSEMBLER__)
__asm__(".symver exp,exp@GLIBC_2.2.5");
__asm__(".symver log,log@GLIBC_2.2.5");
__asm__(".symver pow,pow@GLIBC_2.2.5");
__asm__(".symver exp2,exp2@GLIBC_2.2.5");
__asm__(".symver log2,log2@GLIBC_2.2.5");
#endif

#endif /* MAREY_GLIBC_2_28_H */
