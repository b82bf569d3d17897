/* Wine 8.0 (Debian 12) lacks bcryptprimitives.dll, whose ProcessPrng the
 * Rust standard library imports on Windows; this stands in for it under
 * wine only, in the test command. */
#include <windows.h>
#include <bcrypt.h>

BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len)
{
    return BCryptGenRandom(NULL, data, (ULONG)len, BCRYPT_USE_SYSTEM_PREFERRED_RNG) == 0;
}
