/* bcryptprimitives.dll for the Windows test host under wine 8, which lacks
 * it: ProcessPrng (what Rust's std on Windows 10+ draws random bytes from)
 * forwarded to advapi32's RtlGenRandom (SystemFunction036). Windows 10 and
 * 11 have the real one; the FMU never ships this. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG chunk = length > 0x40000000 ? 0x40000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk)) return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
