/* Native kernels of shearcell.analysis.
 *
 * 1. Fast, correctly rounded parser for whitespace-separated numeric tables (LAMMPS dump bodies).
 *
 * parse_table(data, ncols, out, max_rows[, threads]) -> (nrows, consumed, bad_line, why)
 *   Parses up to `max_rows` lines of `data` (bytes-like) into `out` (a writable float64 buffer,
 *   row-major). Each line must hold exactly `ncols` numbers. Returns the rows parsed, the bytes
 *   consumed (through the last row's newline), and on the first bad line its 0-based index and a
 *   reason (bad_line is -1 when all is well). `threads` (default 1) parse stretches of lines in
 *   parallel: the values and the result are the same for any count.
 *
 * Correct rounding (every value is the double Python's float() gives): the decimal mantissa m
 * (up to 19 significant digits) is exact in a uint64; value = m * 10^q.
 * - m < 2^53 and |q| <= 22: m * 10^q in double is exact up to one rounding (Clinger).
 * - otherwise, -342 <= q <= 308: Eisel-Lemire (Lemire, "Number parsing at a gigabyte per
 *   second", Softw. Pract. Exp. 2021): m * 5^q from a 128-bit truncated power of five, which
 *   decides the rounding or says it cannot (then strtod). Integer arithmetic only: no x87 state.
 * - more digits, other exponents, subnormal results, inf, nan: strtod.
 * Digits are read 8 at a time (SWAR), a shorter run by the same word with its tail masked off.
 * Where the CPU has AVX2 (__builtin_cpu_supports, decided once), a token of the usual shape is
 * classified and converted by 32-byte vector operations instead (parse_number_avx2), falling
 * back to the portable parser for anything else; set_simd(0) forces the portable one (tests).
 */
#define PY_SSIZE_T_CLEAN
#ifndef _GNU_SOURCE
#define _GNU_SOURCE   /* memrchr */
#endif
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <pthread.h>

static const double POW10D[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
static const uint64_t POW10U[9] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000, 100000000};

/* 5^q for q in [-342, 308], normalised to 128 bits (high word, low word): truncated for q >= 0,
 * floor(2^b / 5^-q) + 1 for q < 0 (b = z + 127 for q >= -27, else 2z + 128, z = ceil(log2 5^-q),
 * then truncated to 128 bits), as in fast_float; tests/test_readers.py recomputes it. */
#define EL_QMIN (-342)
#define EL_QMAX 308
static const uint64_t POW5_128[2 * (EL_QMAX - EL_QMIN + 1)] = {
    0xeef453d6923bd65aULL, 0x113faa2906a13b3fULL, 0x9558b4661b6565f8ULL, 0x4ac7ca59a424c507ULL,
    0xbaaee17fa23ebf76ULL, 0x5d79bcf00d2df649ULL, 0xe95a99df8ace6f53ULL, 0xf4d82c2c107973dcULL,
    0x91d8a02bb6c10594ULL, 0x79071b9b8a4be869ULL, 0xb64ec836a47146f9ULL, 0x9748e2826cdee284ULL,
    0xe3e27a444d8d98b7ULL, 0xfd1b1b2308169b25ULL, 0x8e6d8c6ab0787f72ULL, 0xfe30f0f5e50e20f7ULL,
    0xb208ef855c969f4fULL, 0xbdbd2d335e51a935ULL, 0xde8b2b66b3bc4723ULL, 0xad2c788035e61382ULL,
    0x8b16fb203055ac76ULL, 0x4c3bcb5021afcc31ULL, 0xaddcb9e83c6b1793ULL, 0xdf4abe242a1bbf3dULL,
    0xd953e8624b85dd78ULL, 0xd71d6dad34a2af0dULL, 0x87d4713d6f33aa6bULL, 0x8672648c40e5ad68ULL,
    0xa9c98d8ccb009506ULL, 0x680efdaf511f18c2ULL, 0xd43bf0effdc0ba48ULL, 0x0212bd1b2566def2ULL,
    0x84a57695fe98746dULL, 0x014bb630f7604b57ULL, 0xa5ced43b7e3e9188ULL, 0x419ea3bd35385e2dULL,
    0xcf42894a5dce35eaULL, 0x52064cac828675b9ULL, 0x818995ce7aa0e1b2ULL, 0x7343efebd1940993ULL,
    0xa1ebfb4219491a1fULL, 0x1014ebe6c5f90bf8ULL, 0xca66fa129f9b60a6ULL, 0xd41a26e077774ef6ULL,
    0xfd00b897478238d0ULL, 0x8920b098955522b4ULL, 0x9e20735e8cb16382ULL, 0x55b46e5f5d5535b0ULL,
    0xc5a890362fddbc62ULL, 0xeb2189f734aa831dULL, 0xf712b443bbd52b7bULL, 0xa5e9ec7501d523e4ULL,
    0x9a6bb0aa55653b2dULL, 0x47b233c92125366eULL, 0xc1069cd4eabe89f8ULL, 0x999ec0bb696e840aULL,
    0xf148440a256e2c76ULL, 0xc00670ea43ca250dULL, 0x96cd2a865764dbcaULL, 0x380406926a5e5728ULL,
    0xbc807527ed3e12bcULL, 0xc605083704f5ecf2ULL, 0xeba09271e88d976bULL, 0xf7864a44c633682eULL,
    0x93445b8731587ea3ULL, 0x7ab3ee6afbe0211dULL, 0xb8157268fdae9e4cULL, 0x5960ea05bad82964ULL,
    0xe61acf033d1a45dfULL, 0x6fb92487298e33bdULL, 0x8fd0c16206306babULL, 0xa5d3b6d479f8e056ULL,
    0xb3c4f1ba87bc8696ULL, 0x8f48a4899877186cULL, 0xe0b62e2929aba83cULL, 0x331acdabfe94de87ULL,
    0x8c71dcd9ba0b4925ULL, 0x9ff0c08b7f1d0b14ULL, 0xaf8e5410288e1b6fULL, 0x07ecf0ae5ee44dd9ULL,
    0xdb71e91432b1a24aULL, 0xc9e82cd9f69d6150ULL, 0x892731ac9faf056eULL, 0xbe311c083a225cd2ULL,
    0xab70fe17c79ac6caULL, 0x6dbd630a48aaf406ULL, 0xd64d3d9db981787dULL, 0x092cbbccdad5b108ULL,
    0x85f0468293f0eb4eULL, 0x25bbf56008c58ea5ULL, 0xa76c582338ed2621ULL, 0xaf2af2b80af6f24eULL,
    0xd1476e2c07286faaULL, 0x1af5af660db4aee1ULL, 0x82cca4db847945caULL, 0x50d98d9fc890ed4dULL,
    0xa37fce126597973cULL, 0xe50ff107bab528a0ULL, 0xcc5fc196fefd7d0cULL, 0x1e53ed49a96272c8ULL,
    0xff77b1fcbebcdc4fULL, 0x25e8e89c13bb0f7aULL, 0x9faacf3df73609b1ULL, 0x77b191618c54e9acULL,
    0xc795830d75038c1dULL, 0xd59df5b9ef6a2417ULL, 0xf97ae3d0d2446f25ULL, 0x4b0573286b44ad1dULL,
    0x9becce62836ac577ULL, 0x4ee367f9430aec32ULL, 0xc2e801fb244576d5ULL, 0x229c41f793cda73fULL,
    0xf3a20279ed56d48aULL, 0x6b43527578c1110fULL, 0x9845418c345644d6ULL, 0x830a13896b78aaa9ULL,
    0xbe5691ef416bd60cULL, 0x23cc986bc656d553ULL, 0xedec366b11c6cb8fULL, 0x2cbfbe86b7ec8aa8ULL,
    0x94b3a202eb1c3f39ULL, 0x7bf7d71432f3d6a9ULL, 0xb9e08a83a5e34f07ULL, 0xdaf5ccd93fb0cc53ULL,
    0xe858ad248f5c22c9ULL, 0xd1b3400f8f9cff68ULL, 0x91376c36d99995beULL, 0x23100809b9c21fa1ULL,
    0xb58547448ffffb2dULL, 0xabd40a0c2832a78aULL, 0xe2e69915b3fff9f9ULL, 0x16c90c8f323f516cULL,
    0x8dd01fad907ffc3bULL, 0xae3da7d97f6792e3ULL, 0xb1442798f49ffb4aULL, 0x99cd11cfdf41779cULL,
    0xdd95317f31c7fa1dULL, 0x40405643d711d583ULL, 0x8a7d3eef7f1cfc52ULL, 0x482835ea666b2572ULL,
    0xad1c8eab5ee43b66ULL, 0xda3243650005eecfULL, 0xd863b256369d4a40ULL, 0x90bed43e40076a82ULL,
    0x873e4f75e2224e68ULL, 0x5a7744a6e804a291ULL, 0xa90de3535aaae202ULL, 0x711515d0a205cb36ULL,
    0xd3515c2831559a83ULL, 0x0d5a5b44ca873e03ULL, 0x8412d9991ed58091ULL, 0xe858790afe9486c2ULL,
    0xa5178fff668ae0b6ULL, 0x626e974dbe39a872ULL, 0xce5d73ff402d98e3ULL, 0xfb0a3d212dc8128fULL,
    0x80fa687f881c7f8eULL, 0x7ce66634bc9d0b99ULL, 0xa139029f6a239f72ULL, 0x1c1fffc1ebc44e80ULL,
    0xc987434744ac874eULL, 0xa327ffb266b56220ULL, 0xfbe9141915d7a922ULL, 0x4bf1ff9f0062baa8ULL,
    0x9d71ac8fada6c9b5ULL, 0x6f773fc3603db4a9ULL, 0xc4ce17b399107c22ULL, 0xcb550fb4384d21d3ULL,
    0xf6019da07f549b2bULL, 0x7e2a53a146606a48ULL, 0x99c102844f94e0fbULL, 0x2eda7444cbfc426dULL,
    0xc0314325637a1939ULL, 0xfa911155fefb5308ULL, 0xf03d93eebc589f88ULL, 0x793555ab7eba27caULL,
    0x96267c7535b763b5ULL, 0x4bc1558b2f3458deULL, 0xbbb01b9283253ca2ULL, 0x9eb1aaedfb016f16ULL,
    0xea9c227723ee8bcbULL, 0x465e15a979c1cadcULL, 0x92a1958a7675175fULL, 0x0bfacd89ec191ec9ULL,
    0xb749faed14125d36ULL, 0xcef980ec671f667bULL, 0xe51c79a85916f484ULL, 0x82b7e12780e7401aULL,
    0x8f31cc0937ae58d2ULL, 0xd1b2ecb8b0908810ULL, 0xb2fe3f0b8599ef07ULL, 0x861fa7e6dcb4aa15ULL,
    0xdfbdcece67006ac9ULL, 0x67a791e093e1d49aULL, 0x8bd6a141006042bdULL, 0xe0c8bb2c5c6d24e0ULL,
    0xaecc49914078536dULL, 0x58fae9f773886e18ULL, 0xda7f5bf590966848ULL, 0xaf39a475506a899eULL,
    0x888f99797a5e012dULL, 0x6d8406c952429603ULL, 0xaab37fd7d8f58178ULL, 0xc8e5087ba6d33b83ULL,
    0xd5605fcdcf32e1d6ULL, 0xfb1e4a9a90880a64ULL, 0x855c3be0a17fcd26ULL, 0x5cf2eea09a55067fULL,
    0xa6b34ad8c9dfc06fULL, 0xf42faa48c0ea481eULL, 0xd0601d8efc57b08bULL, 0xf13b94daf124da26ULL,
    0x823c12795db6ce57ULL, 0x76c53d08d6b70858ULL, 0xa2cb1717b52481edULL, 0x54768c4b0c64ca6eULL,
    0xcb7ddcdda26da268ULL, 0xa9942f5dcf7dfd09ULL, 0xfe5d54150b090b02ULL, 0xd3f93b35435d7c4cULL,
    0x9efa548d26e5a6e1ULL, 0xc47bc5014a1a6dafULL, 0xc6b8e9b0709f109aULL, 0x359ab6419ca1091bULL,
    0xf867241c8cc6d4c0ULL, 0xc30163d203c94b62ULL, 0x9b407691d7fc44f8ULL, 0x79e0de63425dcf1dULL,
    0xc21094364dfb5636ULL, 0x985915fc12f542e4ULL, 0xf294b943e17a2bc4ULL, 0x3e6f5b7b17b2939dULL,
    0x979cf3ca6cec5b5aULL, 0xa705992ceecf9c42ULL, 0xbd8430bd08277231ULL, 0x50c6ff782a838353ULL,
    0xece53cec4a314ebdULL, 0xa4f8bf5635246428ULL, 0x940f4613ae5ed136ULL, 0x871b7795e136be99ULL,
    0xb913179899f68584ULL, 0x28e2557b59846e3fULL, 0xe757dd7ec07426e5ULL, 0x331aeada2fe589cfULL,
    0x9096ea6f3848984fULL, 0x3ff0d2c85def7621ULL, 0xb4bca50b065abe63ULL, 0x0fed077a756b53a9ULL,
    0xe1ebce4dc7f16dfbULL, 0xd3e8495912c62894ULL, 0x8d3360f09cf6e4bdULL, 0x64712dd7abbbd95cULL,
    0xb080392cc4349decULL, 0xbd8d794d96aacfb3ULL, 0xdca04777f541c567ULL, 0xecf0d7a0fc5583a0ULL,
    0x89e42caaf9491b60ULL, 0xf41686c49db57244ULL, 0xac5d37d5b79b6239ULL, 0x311c2875c522ced5ULL,
    0xd77485cb25823ac7ULL, 0x7d633293366b828bULL, 0x86a8d39ef77164bcULL, 0xae5dff9c02033197ULL,
    0xa8530886b54dbdebULL, 0xd9f57f830283fdfcULL, 0xd267caa862a12d66ULL, 0xd072df63c324fd7bULL,
    0x8380dea93da4bc60ULL, 0x4247cb9e59f71e6dULL, 0xa46116538d0deb78ULL, 0x52d9be85f074e608ULL,
    0xcd795be870516656ULL, 0x67902e276c921f8bULL, 0x806bd9714632dff6ULL, 0x00ba1cd8a3db53b6ULL,
    0xa086cfcd97bf97f3ULL, 0x80e8a40eccd228a4ULL, 0xc8a883c0fdaf7df0ULL, 0x6122cd128006b2cdULL,
    0xfad2a4b13d1b5d6cULL, 0x796b805720085f81ULL, 0x9cc3a6eec6311a63ULL, 0xcbe3303674053bb0ULL,
    0xc3f490aa77bd60fcULL, 0xbedbfc4411068a9cULL, 0xf4f1b4d515acb93bULL, 0xee92fb5515482d44ULL,
    0x991711052d8bf3c5ULL, 0x751bdd152d4d1c4aULL, 0xbf5cd54678eef0b6ULL, 0xd262d45a78a0635dULL,
    0xef340a98172aace4ULL, 0x86fb897116c87c34ULL, 0x9580869f0e7aac0eULL, 0xd45d35e6ae3d4da0ULL,
    0xbae0a846d2195712ULL, 0x8974836059cca109ULL, 0xe998d258869facd7ULL, 0x2bd1a438703fc94bULL,
    0x91ff83775423cc06ULL, 0x7b6306a34627ddcfULL, 0xb67f6455292cbf08ULL, 0x1a3bc84c17b1d542ULL,
    0xe41f3d6a7377eecaULL, 0x20caba5f1d9e4a93ULL, 0x8e938662882af53eULL, 0x547eb47b7282ee9cULL,
    0xb23867fb2a35b28dULL, 0xe99e619a4f23aa43ULL, 0xdec681f9f4c31f31ULL, 0x6405fa00e2ec94d4ULL,
    0x8b3c113c38f9f37eULL, 0xde83bc408dd3dd04ULL, 0xae0b158b4738705eULL, 0x9624ab50b148d445ULL,
    0xd98ddaee19068c76ULL, 0x3badd624dd9b0957ULL, 0x87f8a8d4cfa417c9ULL, 0xe54ca5d70a80e5d6ULL,
    0xa9f6d30a038d1dbcULL, 0x5e9fcf4ccd211f4cULL, 0xd47487cc8470652bULL, 0x7647c3200069671fULL,
    0x84c8d4dfd2c63f3bULL, 0x29ecd9f40041e073ULL, 0xa5fb0a17c777cf09ULL, 0xf468107100525890ULL,
    0xcf79cc9db955c2ccULL, 0x7182148d4066eeb4ULL, 0x81ac1fe293d599bfULL, 0xc6f14cd848405530ULL,
    0xa21727db38cb002fULL, 0xb8ada00e5a506a7cULL, 0xca9cf1d206fdc03bULL, 0xa6d90811f0e4851cULL,
    0xfd442e4688bd304aULL, 0x908f4a166d1da663ULL, 0x9e4a9cec15763e2eULL, 0x9a598e4e043287feULL,
    0xc5dd44271ad3cdbaULL, 0x40eff1e1853f29fdULL, 0xf7549530e188c128ULL, 0xd12bee59e68ef47cULL,
    0x9a94dd3e8cf578b9ULL, 0x82bb74f8301958ceULL, 0xc13a148e3032d6e7ULL, 0xe36a52363c1faf01ULL,
    0xf18899b1bc3f8ca1ULL, 0xdc44e6c3cb279ac1ULL, 0x96f5600f15a7b7e5ULL, 0x29ab103a5ef8c0b9ULL,
    0xbcb2b812db11a5deULL, 0x7415d448f6b6f0e7ULL, 0xebdf661791d60f56ULL, 0x111b495b3464ad21ULL,
    0x936b9fcebb25c995ULL, 0xcab10dd900beec34ULL, 0xb84687c269ef3bfbULL, 0x3d5d514f40eea742ULL,
    0xe65829b3046b0afaULL, 0x0cb4a5a3112a5112ULL, 0x8ff71a0fe2c2e6dcULL, 0x47f0e785eaba72abULL,
    0xb3f4e093db73a093ULL, 0x59ed216765690f56ULL, 0xe0f218b8d25088b8ULL, 0x306869c13ec3532cULL,
    0x8c974f7383725573ULL, 0x1e414218c73a13fbULL, 0xafbd2350644eeacfULL, 0xe5d1929ef90898faULL,
    0xdbac6c247d62a583ULL, 0xdf45f746b74abf39ULL, 0x894bc396ce5da772ULL, 0x6b8bba8c328eb783ULL,
    0xab9eb47c81f5114fULL, 0x066ea92f3f326564ULL, 0xd686619ba27255a2ULL, 0xc80a537b0efefebdULL,
    0x8613fd0145877585ULL, 0xbd06742ce95f5f36ULL, 0xa798fc4196e952e7ULL, 0x2c48113823b73704ULL,
    0xd17f3b51fca3a7a0ULL, 0xf75a15862ca504c5ULL, 0x82ef85133de648c4ULL, 0x9a984d73dbe722fbULL,
    0xa3ab66580d5fdaf5ULL, 0xc13e60d0d2e0ebbaULL, 0xcc963fee10b7d1b3ULL, 0x318df905079926a8ULL,
    0xffbbcfe994e5c61fULL, 0xfdf17746497f7052ULL, 0x9fd561f1fd0f9bd3ULL, 0xfeb6ea8bedefa633ULL,
    0xc7caba6e7c5382c8ULL, 0xfe64a52ee96b8fc0ULL, 0xf9bd690a1b68637bULL, 0x3dfdce7aa3c673b0ULL,
    0x9c1661a651213e2dULL, 0x06bea10ca65c084eULL, 0xc31bfa0fe5698db8ULL, 0x486e494fcff30a62ULL,
    0xf3e2f893dec3f126ULL, 0x5a89dba3c3efccfaULL, 0x986ddb5c6b3a76b7ULL, 0xf89629465a75e01cULL,
    0xbe89523386091465ULL, 0xf6bbb397f1135823ULL, 0xee2ba6c0678b597fULL, 0x746aa07ded582e2cULL,
    0x94db483840b717efULL, 0xa8c2a44eb4571cdcULL, 0xba121a4650e4ddebULL, 0x92f34d62616ce413ULL,
    0xe896a0d7e51e1566ULL, 0x77b020baf9c81d17ULL, 0x915e2486ef32cd60ULL, 0x0ace1474dc1d122eULL,
    0xb5b5ada8aaff80b8ULL, 0x0d819992132456baULL, 0xe3231912d5bf60e6ULL, 0x10e1fff697ed6c69ULL,
    0x8df5efabc5979c8fULL, 0xca8d3ffa1ef463c1ULL, 0xb1736b96b6fd83b3ULL, 0xbd308ff8a6b17cb2ULL,
    0xddd0467c64bce4a0ULL, 0xac7cb3f6d05ddbdeULL, 0x8aa22c0dbef60ee4ULL, 0x6bcdf07a423aa96bULL,
    0xad4ab7112eb3929dULL, 0x86c16c98d2c953c6ULL, 0xd89d64d57a607744ULL, 0xe871c7bf077ba8b7ULL,
    0x87625f056c7c4a8bULL, 0x11471cd764ad4972ULL, 0xa93af6c6c79b5d2dULL, 0xd598e40d3dd89bcfULL,
    0xd389b47879823479ULL, 0x4aff1d108d4ec2c3ULL, 0x843610cb4bf160cbULL, 0xcedf722a585139baULL,
    0xa54394fe1eedb8feULL, 0xc2974eb4ee658828ULL, 0xce947a3da6a9273eULL, 0x733d226229feea32ULL,
    0x811ccc668829b887ULL, 0x0806357d5a3f525fULL, 0xa163ff802a3426a8ULL, 0xca07c2dcb0cf26f7ULL,
    0xc9bcff6034c13052ULL, 0xfc89b393dd02f0b5ULL, 0xfc2c3f3841f17c67ULL, 0xbbac2078d443ace2ULL,
    0x9d9ba7832936edc0ULL, 0xd54b944b84aa4c0dULL, 0xc5029163f384a931ULL, 0x0a9e795e65d4df11ULL,
    0xf64335bcf065d37dULL, 0x4d4617b5ff4a16d5ULL, 0x99ea0196163fa42eULL, 0x504bced1bf8e4e45ULL,
    0xc06481fb9bcf8d39ULL, 0xe45ec2862f71e1d6ULL, 0xf07da27a82c37088ULL, 0x5d767327bb4e5a4cULL,
    0x964e858c91ba2655ULL, 0x3a6a07f8d510f86fULL, 0xbbe226efb628afeaULL, 0x890489f70a55368bULL,
    0xeadab0aba3b2dbe5ULL, 0x2b45ac74ccea842eULL, 0x92c8ae6b464fc96fULL, 0x3b0b8bc90012929dULL,
    0xb77ada0617e3bbcbULL, 0x09ce6ebb40173744ULL, 0xe55990879ddcaabdULL, 0xcc420a6a101d0515ULL,
    0x8f57fa54c2a9eab6ULL, 0x9fa946824a12232dULL, 0xb32df8e9f3546564ULL, 0x47939822dc96abf9ULL,
    0xdff9772470297ebdULL, 0x59787e2b93bc56f7ULL, 0x8bfbea76c619ef36ULL, 0x57eb4edb3c55b65aULL,
    0xaefae51477a06b03ULL, 0xede622920b6b23f1ULL, 0xdab99e59958885c4ULL, 0xe95fab368e45ecedULL,
    0x88b402f7fd75539bULL, 0x11dbcb0218ebb414ULL, 0xaae103b5fcd2a881ULL, 0xd652bdc29f26a119ULL,
    0xd59944a37c0752a2ULL, 0x4be76d3346f0495fULL, 0x857fcae62d8493a5ULL, 0x6f70a4400c562ddbULL,
    0xa6dfbd9fb8e5b88eULL, 0xcb4ccd500f6bb952ULL, 0xd097ad07a71f26b2ULL, 0x7e2000a41346a7a7ULL,
    0x825ecc24c873782fULL, 0x8ed400668c0c28c8ULL, 0xa2f67f2dfa90563bULL, 0x728900802f0f32faULL,
    0xcbb41ef979346bcaULL, 0x4f2b40a03ad2ffb9ULL, 0xfea126b7d78186bcULL, 0xe2f610c84987bfa8ULL,
    0x9f24b832e6b0f436ULL, 0x0dd9ca7d2df4d7c9ULL, 0xc6ede63fa05d3143ULL, 0x91503d1c79720dbbULL,
    0xf8a95fcf88747d94ULL, 0x75a44c6397ce912aULL, 0x9b69dbe1b548ce7cULL, 0xc986afbe3ee11abaULL,
    0xc24452da229b021bULL, 0xfbe85badce996168ULL, 0xf2d56790ab41c2a2ULL, 0xfae27299423fb9c3ULL,
    0x97c560ba6b0919a5ULL, 0xdccd879fc967d41aULL, 0xbdb6b8e905cb600fULL, 0x5400e987bbc1c920ULL,
    0xed246723473e3813ULL, 0x290123e9aab23b68ULL, 0x9436c0760c86e30bULL, 0xf9a0b6720aaf6521ULL,
    0xb94470938fa89bceULL, 0xf808e40e8d5b3e69ULL, 0xe7958cb87392c2c2ULL, 0xb60b1d1230b20e04ULL,
    0x90bd77f3483bb9b9ULL, 0xb1c6f22b5e6f48c2ULL, 0xb4ecd5f01a4aa828ULL, 0x1e38aeb6360b1af3ULL,
    0xe2280b6c20dd5232ULL, 0x25c6da63c38de1b0ULL, 0x8d590723948a535fULL, 0x579c487e5a38ad0eULL,
    0xb0af48ec79ace837ULL, 0x2d835a9df0c6d851ULL, 0xdcdb1b2798182244ULL, 0xf8e431456cf88e65ULL,
    0x8a08f0f8bf0f156bULL, 0x1b8e9ecb641b58ffULL, 0xac8b2d36eed2dac5ULL, 0xe272467e3d222f3fULL,
    0xd7adf884aa879177ULL, 0x5b0ed81dcc6abb0fULL, 0x86ccbb52ea94baeaULL, 0x98e947129fc2b4e9ULL,
    0xa87fea27a539e9a5ULL, 0x3f2398d747b36224ULL, 0xd29fe4b18e88640eULL, 0x8eec7f0d19a03aadULL,
    0x83a3eeeef9153e89ULL, 0x1953cf68300424acULL, 0xa48ceaaab75a8e2bULL, 0x5fa8c3423c052dd7ULL,
    0xcdb02555653131b6ULL, 0x3792f412cb06794dULL, 0x808e17555f3ebf11ULL, 0xe2bbd88bbee40bd0ULL,
    0xa0b19d2ab70e6ed6ULL, 0x5b6aceaeae9d0ec4ULL, 0xc8de047564d20a8bULL, 0xf245825a5a445275ULL,
    0xfb158592be068d2eULL, 0xeed6e2f0f0d56712ULL, 0x9ced737bb6c4183dULL, 0x55464dd69685606bULL,
    0xc428d05aa4751e4cULL, 0xaa97e14c3c26b886ULL, 0xf53304714d9265dfULL, 0xd53dd99f4b3066a8ULL,
    0x993fe2c6d07b7fabULL, 0xe546a8038efe4029ULL, 0xbf8fdb78849a5f96ULL, 0xde98520472bdd033ULL,
    0xef73d256a5c0f77cULL, 0x963e66858f6d4440ULL, 0x95a8637627989aadULL, 0xdde7001379a44aa8ULL,
    0xbb127c53b17ec159ULL, 0x5560c018580d5d52ULL, 0xe9d71b689dde71afULL, 0xaab8f01e6e10b4a6ULL,
    0x9226712162ab070dULL, 0xcab3961304ca70e8ULL, 0xb6b00d69bb55c8d1ULL, 0x3d607b97c5fd0d22ULL,
    0xe45c10c42a2b3b05ULL, 0x8cb89a7db77c506aULL, 0x8eb98a7a9a5b04e3ULL, 0x77f3608e92adb242ULL,
    0xb267ed1940f1c61cULL, 0x55f038b237591ed3ULL, 0xdf01e85f912e37a3ULL, 0x6b6c46dec52f6688ULL,
    0x8b61313bbabce2c6ULL, 0x2323ac4b3b3da015ULL, 0xae397d8aa96c1b77ULL, 0xabec975e0a0d081aULL,
    0xd9c7dced53c72255ULL, 0x96e7bd358c904a21ULL, 0x881cea14545c7575ULL, 0x7e50d64177da2e54ULL,
    0xaa242499697392d2ULL, 0xdde50bd1d5d0b9e9ULL, 0xd4ad2dbfc3d07787ULL, 0x955e4ec64b44e864ULL,
    0x84ec3c97da624ab4ULL, 0xbd5af13bef0b113eULL, 0xa6274bbdd0fadd61ULL, 0xecb1ad8aeacdd58eULL,
    0xcfb11ead453994baULL, 0x67de18eda5814af2ULL, 0x81ceb32c4b43fcf4ULL, 0x80eacf948770ced7ULL,
    0xa2425ff75e14fc31ULL, 0xa1258379a94d028dULL, 0xcad2f7f5359a3b3eULL, 0x096ee45813a04330ULL,
    0xfd87b5f28300ca0dULL, 0x8bca9d6e188853fcULL, 0x9e74d1b791e07e48ULL, 0x775ea264cf55347eULL,
    0xc612062576589ddaULL, 0x95364afe032a819eULL, 0xf79687aed3eec551ULL, 0x3a83ddbd83f52205ULL,
    0x9abe14cd44753b52ULL, 0xc4926a9672793543ULL, 0xc16d9a0095928a27ULL, 0x75b7053c0f178294ULL,
    0xf1c90080baf72cb1ULL, 0x5324c68b12dd6339ULL, 0x971da05074da7beeULL, 0xd3f6fc16ebca5e04ULL,
    0xbce5086492111aeaULL, 0x88f4bb1ca6bcf585ULL, 0xec1e4a7db69561a5ULL, 0x2b31e9e3d06c32e6ULL,
    0x9392ee8e921d5d07ULL, 0x3aff322e62439fd0ULL, 0xb877aa3236a4b449ULL, 0x09befeb9fad487c3ULL,
    0xe69594bec44de15bULL, 0x4c2ebe687989a9b4ULL, 0x901d7cf73ab0acd9ULL, 0x0f9d37014bf60a11ULL,
    0xb424dc35095cd80fULL, 0x538484c19ef38c95ULL, 0xe12e13424bb40e13ULL, 0x2865a5f206b06fbaULL,
    0x8cbccc096f5088cbULL, 0xf93f87b7442e45d4ULL, 0xafebff0bcb24aafeULL, 0xf78f69a51539d749ULL,
    0xdbe6fecebdedd5beULL, 0xb573440e5a884d1cULL, 0x89705f4136b4a597ULL, 0x31680a88f8953031ULL,
    0xabcc77118461cefcULL, 0xfdc20d2b36ba7c3eULL, 0xd6bf94d5e57a42bcULL, 0x3d32907604691b4dULL,
    0x8637bd05af6c69b5ULL, 0xa63f9a49c2c1b110ULL, 0xa7c5ac471b478423ULL, 0x0fcf80dc33721d54ULL,
    0xd1b71758e219652bULL, 0xd3c36113404ea4a9ULL, 0x83126e978d4fdf3bULL, 0x645a1cac083126eaULL,
    0xa3d70a3d70a3d70aULL, 0x3d70a3d70a3d70a4ULL, 0xccccccccccccccccULL, 0xcccccccccccccccdULL,
    0x8000000000000000ULL, 0x0000000000000000ULL, 0xa000000000000000ULL, 0x0000000000000000ULL,
    0xc800000000000000ULL, 0x0000000000000000ULL, 0xfa00000000000000ULL, 0x0000000000000000ULL,
    0x9c40000000000000ULL, 0x0000000000000000ULL, 0xc350000000000000ULL, 0x0000000000000000ULL,
    0xf424000000000000ULL, 0x0000000000000000ULL, 0x9896800000000000ULL, 0x0000000000000000ULL,
    0xbebc200000000000ULL, 0x0000000000000000ULL, 0xee6b280000000000ULL, 0x0000000000000000ULL,
    0x9502f90000000000ULL, 0x0000000000000000ULL, 0xba43b74000000000ULL, 0x0000000000000000ULL,
    0xe8d4a51000000000ULL, 0x0000000000000000ULL, 0x9184e72a00000000ULL, 0x0000000000000000ULL,
    0xb5e620f480000000ULL, 0x0000000000000000ULL, 0xe35fa931a0000000ULL, 0x0000000000000000ULL,
    0x8e1bc9bf04000000ULL, 0x0000000000000000ULL, 0xb1a2bc2ec5000000ULL, 0x0000000000000000ULL,
    0xde0b6b3a76400000ULL, 0x0000000000000000ULL, 0x8ac7230489e80000ULL, 0x0000000000000000ULL,
    0xad78ebc5ac620000ULL, 0x0000000000000000ULL, 0xd8d726b7177a8000ULL, 0x0000000000000000ULL,
    0x878678326eac9000ULL, 0x0000000000000000ULL, 0xa968163f0a57b400ULL, 0x0000000000000000ULL,
    0xd3c21bcecceda100ULL, 0x0000000000000000ULL, 0x84595161401484a0ULL, 0x0000000000000000ULL,
    0xa56fa5b99019a5c8ULL, 0x0000000000000000ULL, 0xcecb8f27f4200f3aULL, 0x0000000000000000ULL,
    0x813f3978f8940984ULL, 0x4000000000000000ULL, 0xa18f07d736b90be5ULL, 0x5000000000000000ULL,
    0xc9f2c9cd04674edeULL, 0xa400000000000000ULL, 0xfc6f7c4045812296ULL, 0x4d00000000000000ULL,
    0x9dc5ada82b70b59dULL, 0xf020000000000000ULL, 0xc5371912364ce305ULL, 0x6c28000000000000ULL,
    0xf684df56c3e01bc6ULL, 0xc732000000000000ULL, 0x9a130b963a6c115cULL, 0x3c7f400000000000ULL,
    0xc097ce7bc90715b3ULL, 0x4b9f100000000000ULL, 0xf0bdc21abb48db20ULL, 0x1e86d40000000000ULL,
    0x96769950b50d88f4ULL, 0x1314448000000000ULL, 0xbc143fa4e250eb31ULL, 0x17d955a000000000ULL,
    0xeb194f8e1ae525fdULL, 0x5dcfab0800000000ULL, 0x92efd1b8d0cf37beULL, 0x5aa1cae500000000ULL,
    0xb7abc627050305adULL, 0xf14a3d9e40000000ULL, 0xe596b7b0c643c719ULL, 0x6d9ccd05d0000000ULL,
    0x8f7e32ce7bea5c6fULL, 0xe4820023a2000000ULL, 0xb35dbf821ae4f38bULL, 0xdda2802c8a800000ULL,
    0xe0352f62a19e306eULL, 0xd50b2037ad200000ULL, 0x8c213d9da502de45ULL, 0x4526f422cc340000ULL,
    0xaf298d050e4395d6ULL, 0x9670b12b7f410000ULL, 0xdaf3f04651d47b4cULL, 0x3c0cdd765f114000ULL,
    0x88d8762bf324cd0fULL, 0xa5880a69fb6ac800ULL, 0xab0e93b6efee0053ULL, 0x8eea0d047a457a00ULL,
    0xd5d238a4abe98068ULL, 0x72a4904598d6d880ULL, 0x85a36366eb71f041ULL, 0x47a6da2b7f864750ULL,
    0xa70c3c40a64e6c51ULL, 0x999090b65f67d924ULL, 0xd0cf4b50cfe20765ULL, 0xfff4b4e3f741cf6dULL,
    0x82818f1281ed449fULL, 0xbff8f10e7a8921a4ULL, 0xa321f2d7226895c7ULL, 0xaff72d52192b6a0dULL,
    0xcbea6f8ceb02bb39ULL, 0x9bf4f8a69f764490ULL, 0xfee50b7025c36a08ULL, 0x02f236d04753d5b4ULL,
    0x9f4f2726179a2245ULL, 0x01d762422c946590ULL, 0xc722f0ef9d80aad6ULL, 0x424d3ad2b7b97ef5ULL,
    0xf8ebad2b84e0d58bULL, 0xd2e0898765a7deb2ULL, 0x9b934c3b330c8577ULL, 0x63cc55f49f88eb2fULL,
    0xc2781f49ffcfa6d5ULL, 0x3cbf6b71c76b25fbULL, 0xf316271c7fc3908aULL, 0x8bef464e3945ef7aULL,
    0x97edd871cfda3a56ULL, 0x97758bf0e3cbb5acULL, 0xbde94e8e43d0c8ecULL, 0x3d52eeed1cbea317ULL,
    0xed63a231d4c4fb27ULL, 0x4ca7aaa863ee4bddULL, 0x945e455f24fb1cf8ULL, 0x8fe8caa93e74ef6aULL,
    0xb975d6b6ee39e436ULL, 0xb3e2fd538e122b44ULL, 0xe7d34c64a9c85d44ULL, 0x60dbbca87196b616ULL,
    0x90e40fbeea1d3a4aULL, 0xbc8955e946fe31cdULL, 0xb51d13aea4a488ddULL, 0x6babab6398bdbe41ULL,
    0xe264589a4dcdab14ULL, 0xc696963c7eed2dd1ULL, 0x8d7eb76070a08aecULL, 0xfc1e1de5cf543ca2ULL,
    0xb0de65388cc8ada8ULL, 0x3b25a55f43294bcbULL, 0xdd15fe86affad912ULL, 0x49ef0eb713f39ebeULL,
    0x8a2dbf142dfcc7abULL, 0x6e3569326c784337ULL, 0xacb92ed9397bf996ULL, 0x49c2c37f07965404ULL,
    0xd7e77a8f87daf7fbULL, 0xdc33745ec97be906ULL, 0x86f0ac99b4e8dafdULL, 0x69a028bb3ded71a3ULL,
    0xa8acd7c0222311bcULL, 0xc40832ea0d68ce0cULL, 0xd2d80db02aabd62bULL, 0xf50a3fa490c30190ULL,
    0x83c7088e1aab65dbULL, 0x792667c6da79e0faULL, 0xa4b8cab1a1563f52ULL, 0x577001b891185938ULL,
    0xcde6fd5e09abcf26ULL, 0xed4c0226b55e6f86ULL, 0x80b05e5ac60b6178ULL, 0x544f8158315b05b4ULL,
    0xa0dc75f1778e39d6ULL, 0x696361ae3db1c721ULL, 0xc913936dd571c84cULL, 0x03bc3a19cd1e38e9ULL,
    0xfb5878494ace3a5fULL, 0x04ab48a04065c723ULL, 0x9d174b2dcec0e47bULL, 0x62eb0d64283f9c76ULL,
    0xc45d1df942711d9aULL, 0x3ba5d0bd324f8394ULL, 0xf5746577930d6500ULL, 0xca8f44ec7ee36479ULL,
    0x9968bf6abbe85f20ULL, 0x7e998b13cf4e1ecbULL, 0xbfc2ef456ae276e8ULL, 0x9e3fedd8c321a67eULL,
    0xefb3ab16c59b14a2ULL, 0xc5cfe94ef3ea101eULL, 0x95d04aee3b80ece5ULL, 0xbba1f1d158724a12ULL,
    0xbb445da9ca61281fULL, 0x2a8a6e45ae8edc97ULL, 0xea1575143cf97226ULL, 0xf52d09d71a3293bdULL,
    0x924d692ca61be758ULL, 0x593c2626705f9c56ULL, 0xb6e0c377cfa2e12eULL, 0x6f8b2fb00c77836cULL,
    0xe498f455c38b997aULL, 0x0b6dfb9c0f956447ULL, 0x8edf98b59a373fecULL, 0x4724bd4189bd5eacULL,
    0xb2977ee300c50fe7ULL, 0x58edec91ec2cb657ULL, 0xdf3d5e9bc0f653e1ULL, 0x2f2967b66737e3edULL,
    0x8b865b215899f46cULL, 0xbd79e0d20082ee74ULL, 0xae67f1e9aec07187ULL, 0xecd8590680a3aa11ULL,
    0xda01ee641a708de9ULL, 0xe80e6f4820cc9495ULL, 0x884134fe908658b2ULL, 0x3109058d147fdcddULL,
    0xaa51823e34a7eedeULL, 0xbd4b46f0599fd415ULL, 0xd4e5e2cdc1d1ea96ULL, 0x6c9e18ac7007c91aULL,
    0x850fadc09923329eULL, 0x03e2cf6bc604ddb0ULL, 0xa6539930bf6bff45ULL, 0x84db8346b786151cULL,
    0xcfe87f7cef46ff16ULL, 0xe612641865679a63ULL, 0x81f14fae158c5f6eULL, 0x4fcb7e8f3f60c07eULL,
    0xa26da3999aef7749ULL, 0xe3be5e330f38f09dULL, 0xcb090c8001ab551cULL, 0x5cadf5bfd3072cc5ULL,
    0xfdcb4fa002162a63ULL, 0x73d9732fc7c8f7f6ULL, 0x9e9f11c4014dda7eULL, 0x2867e7fddcdd9afaULL,
    0xc646d63501a1511dULL, 0xb281e1fd541501b8ULL, 0xf7d88bc24209a565ULL, 0x1f225a7ca91a4226ULL,
    0x9ae757596946075fULL, 0x3375788de9b06958ULL, 0xc1a12d2fc3978937ULL, 0x0052d6b1641c83aeULL,
    0xf209787bb47d6b84ULL, 0xc0678c5dbd23a49aULL, 0x9745eb4d50ce6332ULL, 0xf840b7ba963646e0ULL,
    0xbd176620a501fbffULL, 0xb650e5a93bc3d898ULL, 0xec5d3fa8ce427affULL, 0xa3e51f138ab4cebeULL,
    0x93ba47c980e98cdfULL, 0xc66f336c36b10137ULL, 0xb8a8d9bbe123f017ULL, 0xb80b0047445d4184ULL,
    0xe6d3102ad96cec1dULL, 0xa60dc059157491e5ULL, 0x9043ea1ac7e41392ULL, 0x87c89837ad68db2fULL,
    0xb454e4a179dd1877ULL, 0x29babe4598c311fbULL, 0xe16a1dc9d8545e94ULL, 0xf4296dd6fef3d67aULL,
    0x8ce2529e2734bb1dULL, 0x1899e4a65f58660cULL, 0xb01ae745b101e9e4ULL, 0x5ec05dcff72e7f8fULL,
    0xdc21a1171d42645dULL, 0x76707543f4fa1f73ULL, 0x899504ae72497ebaULL, 0x6a06494a791c53a8ULL,
    0xabfa45da0edbde69ULL, 0x0487db9d17636892ULL, 0xd6f8d7509292d603ULL, 0x45a9d2845d3c42b6ULL,
    0x865b86925b9bc5c2ULL, 0x0b8a2392ba45a9b2ULL, 0xa7f26836f282b732ULL, 0x8e6cac7768d7141eULL,
    0xd1ef0244af2364ffULL, 0x3207d795430cd926ULL, 0x8335616aed761f1fULL, 0x7f44e6bd49e807b8ULL,
    0xa402b9c5a8d3a6e7ULL, 0x5f16206c9c6209a6ULL, 0xcd036837130890a1ULL, 0x36dba887c37a8c0fULL,
    0x802221226be55a64ULL, 0xc2494954da2c9789ULL, 0xa02aa96b06deb0fdULL, 0xf2db9baa10b7bd6cULL,
    0xc83553c5c8965d3dULL, 0x6f92829494e5acc7ULL, 0xfa42a8b73abbf48cULL, 0xcb772339ba1f17f9ULL,
    0x9c69a97284b578d7ULL, 0xff2a760414536efbULL, 0xc38413cf25e2d70dULL, 0xfef5138519684abaULL,
    0xf46518c2ef5b8cd1ULL, 0x7eb258665fc25d69ULL, 0x98bf2f79d5993802ULL, 0xef2f773ffbd97a61ULL,
    0xbeeefb584aff8603ULL, 0xaafb550ffacfd8faULL, 0xeeaaba2e5dbf6784ULL, 0x95ba2a53f983cf38ULL,
    0x952ab45cfa97a0b2ULL, 0xdd945a747bf26183ULL, 0xba756174393d88dfULL, 0x94f971119aeef9e4ULL,
    0xe912b9d1478ceb17ULL, 0x7a37cd5601aab85dULL, 0x91abb422ccb812eeULL, 0xac62e055c10ab33aULL,
    0xb616a12b7fe617aaULL, 0x577b986b314d6009ULL, 0xe39c49765fdf9d94ULL, 0xed5a7e85fda0b80bULL,
    0x8e41ade9fbebc27dULL, 0x14588f13be847307ULL, 0xb1d219647ae6b31cULL, 0x596eb2d8ae258fc8ULL,
    0xde469fbd99a05fe3ULL, 0x6fca5f8ed9aef3bbULL, 0x8aec23d680043beeULL, 0x25de7bb9480d5854ULL,
    0xada72ccc20054ae9ULL, 0xaf561aa79a10ae6aULL, 0xd910f7ff28069da4ULL, 0x1b2ba1518094da04ULL,
    0x87aa9aff79042286ULL, 0x90fb44d2f05d0842ULL, 0xa99541bf57452b28ULL, 0x353a1607ac744a53ULL,
    0xd3fa922f2d1675f2ULL, 0x42889b8997915ce8ULL, 0x847c9b5d7c2e09b7ULL, 0x69956135febada11ULL,
    0xa59bc234db398c25ULL, 0x43fab9837e699095ULL, 0xcf02b2c21207ef2eULL, 0x94f967e45e03f4bbULL,
    0x8161afb94b44f57dULL, 0x1d1be0eebac278f5ULL, 0xa1ba1ba79e1632dcULL, 0x6462d92a69731732ULL,
    0xca28a291859bbf93ULL, 0x7d7b8f7503cfdcfeULL, 0xfcb2cb35e702af78ULL, 0x5cda735244c3d43eULL,
    0x9defbf01b061adabULL, 0x3a0888136afa64a7ULL, 0xc56baec21c7a1916ULL, 0x088aaa1845b8fdd0ULL,
    0xf6c69a72a3989f5bULL, 0x8aad549e57273d45ULL, 0x9a3c2087a63f6399ULL, 0x36ac54e2f678864bULL,
    0xc0cb28a98fcf3c7fULL, 0x84576a1bb416a7ddULL, 0xf0fdf2d3f3c30b9fULL, 0x656d44a2a11c51d5ULL,
    0x969eb7c47859e743ULL, 0x9f644ae5a4b1b325ULL, 0xbc4665b596706114ULL, 0x873d5d9f0dde1feeULL,
    0xeb57ff22fc0c7959ULL, 0xa90cb506d155a7eaULL, 0x9316ff75dd87cbd8ULL, 0x09a7f12442d588f2ULL,
    0xb7dcbf5354e9beceULL, 0x0c11ed6d538aeb2fULL, 0xe5d3ef282a242e81ULL, 0x8f1668c8a86da5faULL,
    0x8fa475791a569d10ULL, 0xf96e017d694487bcULL, 0xb38d92d760ec4455ULL, 0x37c981dcc395a9acULL,
    0xe070f78d3927556aULL, 0x85bbe253f47b1417ULL, 0x8c469ab843b89562ULL, 0x93956d7478ccec8eULL,
    0xaf58416654a6babbULL, 0x387ac8d1970027b2ULL, 0xdb2e51bfe9d0696aULL, 0x06997b05fcc0319eULL,
    0x88fcf317f22241e2ULL, 0x441fece3bdf81f03ULL, 0xab3c2fddeeaad25aULL, 0xd527e81cad7626c3ULL,
    0xd60b3bd56a5586f1ULL, 0x8a71e223d8d3b074ULL, 0x85c7056562757456ULL, 0xf6872d5667844e49ULL,
    0xa738c6bebb12d16cULL, 0xb428f8ac016561dbULL, 0xd106f86e69d785c7ULL, 0xe13336d701beba52ULL,
    0x82a45b450226b39cULL, 0xecc0024661173473ULL, 0xa34d721642b06084ULL, 0x27f002d7f95d0190ULL,
    0xcc20ce9bd35c78a5ULL, 0x31ec038df7b441f4ULL, 0xff290242c83396ceULL, 0x7e67047175a15271ULL,
    0x9f79a169bd203e41ULL, 0x0f0062c6e984d386ULL, 0xc75809c42c684dd1ULL, 0x52c07b78a3e60868ULL,
    0xf92e0c3537826145ULL, 0xa7709a56ccdf8a82ULL, 0x9bbcc7a142b17ccbULL, 0x88a66076400bb691ULL,
    0xc2abf989935ddbfeULL, 0x6acff893d00ea435ULL, 0xf356f7ebf83552feULL, 0x0583f6b8c4124d43ULL,
    0x98165af37b2153deULL, 0xc3727a337a8b704aULL, 0xbe1bf1b059e9a8d6ULL, 0x744f18c0592e4c5cULL,
    0xeda2ee1c7064130cULL, 0x1162def06f79df73ULL, 0x9485d4d1c63e8be7ULL, 0x8addcb5645ac2ba8ULL,
    0xb9a74a0637ce2ee1ULL, 0x6d953e2bd7173692ULL, 0xe8111c87c5c1ba99ULL, 0xc8fa8db6ccdd0437ULL,
    0x910ab1d4db9914a0ULL, 0x1d9c9892400a22a2ULL, 0xb54d5e4a127f59c8ULL, 0x2503beb6d00cab4bULL,
    0xe2a0b5dc971f303aULL, 0x2e44ae64840fd61dULL, 0x8da471a9de737e24ULL, 0x5ceaecfed289e5d2ULL,
    0xb10d8e1456105dadULL, 0x7425a83e872c5f47ULL, 0xdd50f1996b947518ULL, 0xd12f124e28f77719ULL,
    0x8a5296ffe33cc92fULL, 0x82bd6b70d99aaa6fULL, 0xace73cbfdc0bfb7bULL, 0x636cc64d1001550bULL,
    0xd8210befd30efa5aULL, 0x3c47f7e05401aa4eULL, 0x8714a775e3e95c78ULL, 0x65acfaec34810a71ULL,
    0xa8d9d1535ce3b396ULL, 0x7f1839a741a14d0dULL, 0xd31045a8341ca07cULL, 0x1ede48111209a050ULL,
    0x83ea2b892091e44dULL, 0x934aed0aab460432ULL, 0xa4e4b66b68b65d60ULL, 0xf81da84d5617853fULL,
    0xce1de40642e3f4b9ULL, 0x36251260ab9d668eULL, 0x80d2ae83e9ce78f3ULL, 0xc1d72b7c6b426019ULL,
    0xa1075a24e4421730ULL, 0xb24cf65b8612f81fULL, 0xc94930ae1d529cfcULL, 0xdee033f26797b627ULL,
    0xfb9b7cd9a4a7443cULL, 0x169840ef017da3b1ULL, 0x9d412e0806e88aa5ULL, 0x8e1f289560ee864eULL,
    0xc491798a08a2ad4eULL, 0xf1a6f2bab92a27e2ULL, 0xf5b5d7ec8acb58a2ULL, 0xae10af696774b1dbULL,
    0x9991a6f3d6bf1765ULL, 0xacca6da1e0a8ef29ULL, 0xbff610b0cc6edd3fULL, 0x17fd090a58d32af3ULL,
    0xeff394dcff8a948eULL, 0xddfc4b4cef07f5b0ULL, 0x95f83d0a1fb69cd9ULL, 0x4abdaf101564f98eULL,
    0xbb764c4ca7a4440fULL, 0x9d6d1ad41abe37f1ULL, 0xea53df5fd18d5513ULL, 0x84c86189216dc5edULL,
    0x92746b9be2f8552cULL, 0x32fd3cf5b4e49bb4ULL, 0xb7118682dbb66a77ULL, 0x3fbc8c33221dc2a1ULL,
    0xe4d5e82392a40515ULL, 0x0fabaf3feaa5334aULL, 0x8f05b1163ba6832dULL, 0x29cb4d87f2a7400eULL,
    0xb2c71d5bca9023f8ULL, 0x743e20e9ef511012ULL, 0xdf78e4b2bd342cf6ULL, 0x914da9246b255416ULL,
    0x8bab8eefb6409c1aULL, 0x1ad089b6c2f7548eULL, 0xae9672aba3d0c320ULL, 0xa184ac2473b529b1ULL,
    0xda3c0f568cc4f3e8ULL, 0xc9e5d72d90a2741eULL, 0x8865899617fb1871ULL, 0x7e2fa67c7a658892ULL,
    0xaa7eebfb9df9de8dULL, 0xddbb901b98feeab7ULL, 0xd51ea6fa85785631ULL, 0x552a74227f3ea565ULL,
    0x8533285c936b35deULL, 0xd53a88958f87275fULL, 0xa67ff273b8460356ULL, 0x8a892abaf368f137ULL,
    0xd01fef10a657842cULL, 0x2d2b7569b0432d85ULL, 0x8213f56a67f6b29bULL, 0x9c3b29620e29fc73ULL,
    0xa298f2c501f45f42ULL, 0x8349f3ba91b47b8fULL, 0xcb3f2f7642717713ULL, 0x241c70a936219a73ULL,
    0xfe0efb53d30dd4d7ULL, 0xed238cd383aa0110ULL, 0x9ec95d1463e8a506ULL, 0xf4363804324a40aaULL,
    0xc67bb4597ce2ce48ULL, 0xb143c6053edcd0d5ULL, 0xf81aa16fdc1b81daULL, 0xdd94b7868e94050aULL,
    0x9b10a4e5e9913128ULL, 0xca7cf2b4191c8326ULL, 0xc1d4ce1f63f57d72ULL, 0xfd1c2f611f63a3f0ULL,
    0xf24a01a73cf2dccfULL, 0xbc633b39673c8cecULL, 0x976e41088617ca01ULL, 0xd5be0503e085d813ULL,
    0xbd49d14aa79dbc82ULL, 0x4b2d8644d8a74e18ULL, 0xec9c459d51852ba2ULL, 0xddf8e7d60ed1219eULL,
    0x93e1ab8252f33b45ULL, 0xcabb90e5c942b503ULL, 0xb8da1662e7b00a17ULL, 0x3d6a751f3b936243ULL,
    0xe7109bfba19c0c9dULL, 0x0cc512670a783ad4ULL, 0x906a617d450187e2ULL, 0x27fb2b80668b24c5ULL,
    0xb484f9dc9641e9daULL, 0xb1f9f660802dedf6ULL, 0xe1a63853bbd26451ULL, 0x5e7873f8a0396973ULL,
    0x8d07e33455637eb2ULL, 0xdb0b487b6423e1e8ULL, 0xb049dc016abc5e5fULL, 0x91ce1a9a3d2cda62ULL,
    0xdc5c5301c56b75f7ULL, 0x7641a140cc7810fbULL, 0x89b9b3e11b6329baULL, 0xa9e904c87fcb0a9dULL,
    0xac2820d9623bf429ULL, 0x546345fa9fbdcd44ULL, 0xd732290fbacaf133ULL, 0xa97c177947ad4095ULL,
    0x867f59a9d4bed6c0ULL, 0x49ed8eabcccc485dULL, 0xa81f301449ee8c70ULL, 0x5c68f256bfff5a74ULL,
    0xd226fc195c6a2f8cULL, 0x73832eec6fff3111ULL, 0x83585d8fd9c25db7ULL, 0xc831fd53c5ff7eabULL,
    0xa42e74f3d032f525ULL, 0xba3e7ca8b77f5e55ULL, 0xcd3a1230c43fb26fULL, 0x28ce1bd2e55f35ebULL,
    0x80444b5e7aa7cf85ULL, 0x7980d163cf5b81b3ULL, 0xa0555e361951c366ULL, 0xd7e105bcc332621fULL,
    0xc86ab5c39fa63440ULL, 0x8dd9472bf3fefaa7ULL, 0xfa856334878fc150ULL, 0xb14f98f6f0feb951ULL,
    0x9c935e00d4b9d8d2ULL, 0x6ed1bf9a569f33d3ULL, 0xc3b8358109e84f07ULL, 0x0a862f80ec4700c8ULL,
    0xf4a642e14c6262c8ULL, 0xcd27bb612758c0faULL, 0x98e7e9cccfbd7dbdULL, 0x8038d51cb897789cULL,
    0xbf21e44003acdd2cULL, 0xe0470a63e6bd56c3ULL, 0xeeea5d5004981478ULL, 0x1858ccfce06cac74ULL,
    0x95527a5202df0ccbULL, 0x0f37801e0c43ebc8ULL, 0xbaa718e68396cffdULL, 0xd30560258f54e6baULL,
    0xe950df20247c83fdULL, 0x47c6b82ef32a2069ULL, 0x91d28b7416cdd27eULL, 0x4cdc331d57fa5441ULL,
    0xb6472e511c81471dULL, 0xe0133fe4adf8e952ULL, 0xe3d8f9e563a198e5ULL, 0x58180fddd97723a6ULL,
    0x8e679c2f5e44ff8fULL, 0x570f09eaa7ea7648ULL,
};

/* m * 10^q correctly rounded into *out (m != 0, EL_QMIN <= q <= EL_QMAX); 0 when the 128-bit
 * product cannot decide (or the result is subnormal or overflows): the caller uses strtod. */
static inline int eisel_lemire(uint64_t m, int q, double *out) {
    int lz = __builtin_clzll(m);
    uint64_t w = m << lz;
    const uint64_t *pw = &POW5_128[2 * (q - EL_QMIN)];
    unsigned __int128 first = (unsigned __int128)w * pw[0];
    uint64_t hi = (uint64_t)(first >> 64), lo = (uint64_t)first;
    if ((hi & 0x1FF) == 0x1FF) {                     /* the low 9 of 64 bits (52 + 3 kept) all ones */
        uint64_t sh = (uint64_t)(((unsigned __int128)w * pw[1]) >> 64);
        lo += sh;
        if (sh > lo) hi++;
    }
    if (lo == UINT64_MAX && (q < -27 || q > 55)) return 0;
    int upper = (int)(hi >> 63), shift = upper + 9;
    uint64_t mant = hi >> shift;
    int power2 = (((152170 + 65536) * q) >> 16) + 63 + upper - lz + 1023;
    if (power2 <= 0) return 0;
    if (lo <= 1 && q >= -4 && q <= 23 && (mant & 3) == 1 && (mant << shift) == hi) mant &= ~1ULL;
    mant += mant & 1;
    mant >>= 1;
    if (mant >= (2ULL << 52)) { mant = 1ULL << 52; power2++; }
    if (power2 >= 0x7FF) return 0;
    uint64_t bits = (mant & ~(1ULL << 52)) | ((uint64_t)power2 << 52);
    memcpy(out, &bits, 8);
    return 1;
}

/* a run of digits at p, appended to *m; returns its end and adds its length to *n. Eight bytes
 * at a time while 8 are readable before `end`: the first non-digit byte is found by a bit trick,
 * the digits before it are kept (earlier bytes shifted out as zeros) and combined by SWAR. */
static inline const char *digit_run(const char *p, const char *end, uint64_t *m, int *n) {
    uint64_t acc = *m;
    const char *p0 = p;
    while (p + 8 <= end) {
        uint64_t v;
        memcpy(&v, p, 8);
        uint64_t x = v ^ 0x3030303030303030ULL;      /* a digit byte becomes its value 0..9 */
        /* high bit set in a byte that is not a digit (carries only move up, past the first) */
        uint64_t nd = ((x + 0x7676767676767676ULL) | x) & 0x8080808080808080ULL;
        int k = nd ? __builtin_ctzll(nd) >> 3 : 8;
        uint64_t d = (x << (32 - 4 * k)) << (32 - 4 * k);   /* the k digits in the top bytes */
        d = d * 10 + (d >> 8);
        d = (((d & 0x000000FF000000FFULL) * 0x000F424000000064ULL)
             + (((d >> 16) & 0x000000FF000000FFULL) * 0x0000271000000001ULL)) >> 32;
        acc = acc * POW10U[k] + d;
        p += k;
        if (k < 8) { *m = acc; *n += (int)(p - p0); return p; }
    }
    while (p < end && (unsigned)(*p - '0') < 10) { acc = acc * 10 + (uint64_t)(*p - '0'); p++; }
    *m = acc;
    *n += (int)(p - p0);
    return p;
}

static inline int is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/* Parse one token starting at p (not whitespace). Returns pointer after it, or NULL if invalid. */
static inline const char *parse_number(const char *p, const char *end, double *out) {
    if (p[0] == '0' && p + 1 < end && is_space(p[1])) { *out = 0.0; return p + 1; }
    const char *start = p;
    int neg = 0;
    if (*p == '-' || *p == '+') { neg = (*p == '-'); p++; }
    uint64_t m = 0;
    int dexp = 0, ndig = 0;                      /* ndig counts from the first nonzero digit */
    const char *z0 = p;
    while (p < end && *p == '0') p++;           /* leading zeros are not significant */
    p = digit_run(p, end, &m, &ndig);           /* more than 19 digits: m wrapped, strtod */
    int any = p > z0;
    if (p < end && *p == '.') {
        p++;
        if (ndig == 0) {                        /* 0.000ddd: skip zeros into the exponent */
            const char *z1 = p;
            while (p < end && *p == '0') p++;
            dexp -= (int)(p - z1);
            any |= p > z1;
        }
        int nf = 0;
        p = digit_run(p, end, &m, &nf);
        ndig += nf; dexp -= nf; any |= nf > 0;
    }
    int slow = !any || ndig > 19;               /* inf, nan, garbage, or a mantissa past uint64 */
    if (!slow && p < end && (*p == 'e' || *p == 'E')) {
        const char *q = p + 1;
        int eneg = 0, e = 0, edig = 0;
        if (q < end && (*q == '-' || *q == '+')) { eneg = (*q == '-'); q++; }
        while (q < end && (unsigned)(*q - '0') < 10) { if (e < 100000) e = e * 10 + (*q - '0'); q++; edig++; }
        if (!edig) return NULL;
        dexp += eneg ? -e : e;
        p = q;
    }
    if (!slow && p < end && !is_space(*p)) slow = 1;
    if (!slow) {
        if (m == 0) { *out = neg ? -0.0 : 0.0; return p; }
        if (m < (1ULL << 53) && dexp >= -22 && dexp <= 22) {
            /* Clinger's fast path: both operands exact in double, one rounding */
            double d = dexp >= 0 ? (double)m * POW10D[dexp] : (double)m / POW10D[-dexp];
            *out = neg ? -d : d;
            return p;
        }
        if (dexp >= EL_QMIN && dexp <= EL_QMAX) {
            double d;
            if (eisel_lemire(m, dexp, &d)) { *out = neg ? -d : d; return p; }
        }
    }
    /* slow path: strtod on a NUL-terminated copy of the token */
    const char *t = start;
    while (t < end && !is_space(*t)) t++;
    size_t len = (size_t)(t - start);
    if (len == 0 || len > 400) return NULL;
    char buf[512];
    memcpy(buf, start, len); buf[len] = 0;
    char *stop;
    double d = strtod(buf, &stop);
    if (stop != buf + len) return NULL;
    *out = d;
    return t;
}

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HAVE_AVX2_PATH 1
/* The AVX2 token parser (chosen at run time, see simd_level): one 32-byte load classifies the
 * token [-]digits[.digits][e[+-]digits] (its length, the dot, the leading zeros) without a
 * branch per digit; the digits, the dot squeezed out by blending two loads one byte apart, are
 * right-aligned in a 32-byte window ending at the token's end and combined by multiply-adds into
 * three 8-digit groups. It reads only inside [lo, end): 33 bytes from the token's start and
 * 33 bytes back from its end, both checked here. Anything else (a '+', '.5', more than 19
 * significant digits, tokens of 32 bytes or more, another terminator than ' ', '\n' or 'e')
 * goes to parse_number, so every value is the portable parser's, bit for bit. */
__attribute__((target("avx2")))
static inline const char *parse_number_avx2(const char *lo, const char *p, const char *end, double *out) {
    if (p[0] == '0' && p + 1 < end && is_space(p[1])) { *out = 0.0; return p + 1; }
    int neg = p[0] == '-';
    const char *s = p + neg;
    if (end - s < 33) return parse_number(p, end, out);
    const __m256i v = _mm256_loadu_si256((const __m256i *)s);
    const __m256i d = _mm256_sub_epi8(v, _mm256_set1_epi8('0'));
    const __m256i isdig = _mm256_cmpeq_epi8(_mm256_min_epu8(d, _mm256_set1_epi8(9)), d);
    uint32_t md = (uint32_t)_mm256_movemask_epi8(isdig);
    uint32_t mp = (uint32_t)_mm256_movemask_epi8(_mm256_cmpeq_epi8(v, _mm256_set1_epi8('.')));
    uint32_t mz = (uint32_t)_mm256_movemask_epi8(_mm256_cmpeq_epi8(v, _mm256_set1_epi8('0')));
    uint32_t tok = md | mp;
    if (!(md & 1) || tok == 0xFFFFFFFFu) return parse_number(p, end, out);
    int L = __builtin_ctz(~tok);                       /* the token's digits and dot: [0, L) */
    uint32_t inside = (1u << L) - 1;
    mp &= inside;
    if (mp & (mp - 1)) return parse_number(p, end, out);     /* two dots */
    int hasdot = mp != 0;
    int jd = hasdot ? __builtin_ctz(mp) - L + 32 : -1;        /* the dot's byte in the window */
    int nd = L - hasdot;
    int nfrac = hasdot ? L - 1 - __builtin_ctz(mp) : 0;
    if (nd > 19) {                                     /* more than 19 digits: leading zeros? */
        int lead = __builtin_ctz(~((mz | mp) & inside) | ~inside);   /* leading zeros and dot */
        int nsig = nd - (lead - ((mp & ((1u << lead) - 1)) != 0));
        if (nsig > 19) return parse_number(p, end, out);
    }
    const char *e = s + L;
    if (e - 33 < lo) return parse_number(p, end, out);
    const __m256i idx = _mm256_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
                                         17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31);
    __m256i w0 = _mm256_loadu_si256((const __m256i *)(e - 32));
    __m256i w1 = _mm256_loadu_si256((const __m256i *)(e - 33));
    __m256i c = _mm256_blendv_epi8(w1, w0, _mm256_cmpgt_epi8(idx, _mm256_set1_epi8((char)jd)));
    c = _mm256_and_si256(_mm256_sub_epi8(c, _mm256_set1_epi8('0')),
                         _mm256_cmpgt_epi8(idx, _mm256_set1_epi8((char)(31 - nd))));
    __m256i t = _mm256_maddubs_epi16(c, _mm256_set1_epi16(0x010A));          /* 10 a + b */
    t = _mm256_madd_epi16(t, _mm256_set1_epi32(0x00010064));                 /* 100 ab + cd */
    t = _mm256_packus_epi32(t, t);
    t = _mm256_madd_epi16(t, _mm256_set1_epi32(0x00012710));                 /* 10^4 abcd + efgh */
    uint64_t g01 = (uint64_t)_mm_cvtsi128_si64(_mm256_castsi256_si128(t));
    uint64_t g23 = (uint64_t)_mm_cvtsi128_si64(_mm256_extracti128_si256(t, 1));
    uint64_t m = (g01 >> 32) * 10000000000000000ULL + (g23 & 0xFFFFFFFFu) * 100000000ULL + (g23 >> 32);
    int dexp = -nfrac;
    const char *q = e;
    if (*q == 'e' || *q == 'E') {
        q++;
        int eneg = 0, x = 0, edig = 0;
        if (q < end && (*q == '-' || *q == '+')) { eneg = (*q == '-'); q++; }
        while (q < end && (unsigned)(*q - '0') < 10) { if (x < 100000) x = x * 10 + (*q - '0'); q++; edig++; }
        if (!edig) return parse_number(p, end, out);
        dexp += eneg ? -x : x;
    }
    if (q >= end || (*q != ' ' && *q != '\n')) return parse_number(p, end, out);
    /* Eisel-Lemire for every nonzero mantissa (exact whenever Clinger's path is: both give the
     * correctly rounded double); the sign is the top bit */
    double r = 0.0;
    if (m != 0 && !(dexp >= EL_QMIN && dexp <= EL_QMAX && eisel_lemire(m, dexp, &r))) return parse_number(p, end, out);
    uint64_t bits;
    memcpy(&bits, &r, 8);
    bits |= (uint64_t)neg << 63;
    memcpy(out, &bits, 8);
    return q;
}
#endif

/* which token parser parse_table uses: 0 portable, 1 AVX2 (when the CPU has it); set_simd */
static int simd_level = -1;

static int simd_available(void) {
#ifdef HAVE_AVX2_PATH
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") ? 1 : 0;
#else
    return 0;
#endif
}

/* one stretch of lines: the serial parser, stopping at the first bad line */
typedef struct {
    const char *lo, *p, *end, *stop;    /* lo: the start of the whole text (bytes readable from there) */
    int simd;
    double *out;
    Py_ssize_t ncols, cap, max_rows, rows, bad;
    const char *why;
} parse_part;

#define PARSE_RUN(NAME, ATTR, PARSE_TOKEN) \
ATTR static void NAME(parse_part *P) { \
    const char *p = P->p, *end = P->end; \
    double *out = P->out; \
    const Py_ssize_t ncols = P->ncols, cap = P->cap, max_rows = P->max_rows; \
    Py_ssize_t row = 0, bad = -1, k = 0; \
    const char *why = ""; \
    while (p < end && row < max_rows) { \
        /* one line */ \
        Py_ssize_t c = 0; \
        for (;;) { \
            if (p + 1 < end && p[0] == ' ' && (unsigned char)p[1] > ' ') p++;   /* one space: the usual */ \
            else \
                while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) p++; \
            if (p >= end || *p == '\n') break; \
            if (c >= ncols) { bad = row; why = "more numbers than columns"; goto done; } \
            if (k >= cap) { bad = row; why = "more rows than expected"; goto done; } \
            const char *q = PARSE_TOKEN; \
            if (!q) { bad = row; why = "not a number"; goto done; } \
            p = q; k++; c++; \
        } \
        if (c != ncols) { \
            if (c == 0 && p >= end) break; \
            bad = row; why = c == 0 ? "empty line" : "fewer numbers than columns"; goto done; \
        } \
        row++; \
        if (p < end) p++;  /* newline */ \
    } \
done: \
    P->rows = row; P->bad = bad; P->why = why; P->stop = p; \
}

PARSE_RUN(parse_run_portable, , parse_number(p, end, &out[k]))
#ifdef HAVE_AVX2_PATH
PARSE_RUN(parse_run_avx2, __attribute__((target("avx2"))), parse_number_avx2(P->lo, p, end, &out[k]))
#endif

static void parse_run(parse_part *P) {
#ifdef HAVE_AVX2_PATH
    if (P->simd) { parse_run_avx2(P); return; }
#endif
    parse_run_portable(P);
}

static void *parse_worker(void *arg) { parse_run((parse_part *)arg); return NULL; }

#define PARSE_MAX_THREADS 16
#define PARSE_MIN_BYTES (1 << 20)   /* the least text worth a thread of its own: below, the wait
                                       * for a second thread on a busy machine costs more */

/* parse_table(data, ncols, out, max_rows[, threads]): see the top of this file. With threads > 1
 * and enough text holding all max_rows lines, those lines are cut into stretches of equal row
 * counts, each parsed by its own thread into its rows of `out`; the result (rows, bytes consumed,
 * the first bad line and why) is the serial parser's. */
/* the body of parse_table, without the GIL: parses [base, base + len) (bytes from lo on are
 * readable); see parse_table */
static void parse_core(const char *lo, const char *base, Py_ssize_t len, Py_ssize_t ncols, double *out,
                       Py_ssize_t cap, Py_ssize_t max_rows, Py_ssize_t threads, int simd,
                       Py_ssize_t *rows_, Py_ssize_t *consumed_, Py_ssize_t *bad_, const char **why_) {
    const char *end = base + len;
    Py_ssize_t rows = 0, bad = -1, consumed = 0;
    const char *why = "";
    parse_part parts[PARSE_MAX_THREADS];
    int T = 1;
    if (threads > 1 && ncols > 0 && max_rows > 1 && len >= 2 * PARSE_MIN_BYTES) {
        /* the text of max_rows lines, guessed from the first line's length (checked below) */
        const char *nl = memchr(base, '\n', (size_t)len);
        double guess = nl ? (double)(nl - base + 1) * (double)max_rows : 0.0;
        if (guess > (double)len) guess = (double)len;
        T = (int)(guess / PARSE_MIN_BYTES);
        if (T > threads) T = (int)threads;
        if (T > PARSE_MAX_THREADS) T = PARSE_MAX_THREADS;
        if (T > max_rows) T = (int)max_rows;
        if (T < 2) T = 1;
    }
    if (T > 1) {
        /* one pass over the newlines: stretch t holds rows [max_rows t / T, max_rows (t+1) / T);
         * the text must hold all max_rows lines, each with its newline, else one thread parses */
        const char *cut[PARSE_MAX_THREADS + 1];
        cut[0] = base;
        Py_ssize_t n = 0;
        const char *p = base;
        int t = 1;
        Py_ssize_t next = max_rows * t / T;
        while (n < max_rows && p < end && (p = memchr(p, '\n', (size_t)(end - p))) != NULL) {
            n++; p++;
            if (n == next) { cut[t++] = p; next = t <= T ? max_rows * t / T : -1; }
        }
        if (n < max_rows || cut[T] - base < (Py_ssize_t)T * PARSE_MIN_BYTES / 2) T = 1;
        else
            for (int k = 0; k < T; k++) {
                Py_ssize_t row0 = max_rows * k / T, r = max_rows * (k + 1) / T - row0;
                Py_ssize_t room = cap - row0 * ncols;
                if (room < 0) room = 0;
                if (room > r * ncols) room = r * ncols;
                parse_part P = {lo, cut[k], cut[k + 1], NULL, simd, out + (room ? row0 * ncols : 0), ncols, room, r, 0, -1, ""};
                parts[k] = P;
            }
    }
    if (T == 1) {
        parse_part P = {lo, base, end, NULL, simd, out, ncols, cap, max_rows, 0, -1, ""};
        parse_run(&P);
        rows = P.rows; bad = P.bad; why = P.why; consumed = P.stop - base;
    } else {
        pthread_t tid[PARSE_MAX_THREADS];
        int started[PARSE_MAX_THREADS] = {0};
        for (int t = 1; t < T; t++) started[t] = pthread_create(&tid[t], NULL, parse_worker, &parts[t]) == 0;
        parse_run(&parts[0]);
        for (int t = 1; t < T; t++) {
            if (started[t]) pthread_join(tid[t], NULL);
            else parse_run(&parts[t]);
        }
        Py_ssize_t row0 = 0;
        for (int t = 0; t < T; t++) {      /* the first bad line wins, as in one pass */
            rows = row0 + parts[t].rows;
            consumed = parts[t].stop - base;
            if (parts[t].bad >= 0) { bad = row0 + parts[t].bad; why = parts[t].why; break; }
            row0 += parts[t].max_rows;
        }
    }
    *rows_ = rows; *consumed_ = consumed; *bad_ = bad; *why_ = why;
}

static PyObject *parse_table(PyObject *self, PyObject *args) {
    Py_buffer in, outb;
    Py_ssize_t ncols, max_rows, threads = 1;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*nw*n|n", &in, &ncols, &outb, &max_rows, &threads)) return NULL;
    const char *base = (const char *)in.buf;
    double *out = (double *)outb.buf;
    Py_ssize_t cap = outb.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t rows = 0, bad = -1, consumed = 0;
    const char *why = "";
    if (simd_level < 0) simd_level = simd_available();
    const int simd = simd_level;
    Py_BEGIN_ALLOW_THREADS
    parse_core(base, base, in.len, ncols, out, cap, max_rows, threads, simd, &rows, &consumed, &bad, &why);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&in);
    PyBuffer_Release(&outb);
    return Py_BuildValue("nnns", rows, consumed, bad, why);
}


/* pair_bins(pos, n_primary, dim, w, dl, nbins, sectors, out_s, out_c, out_r, threads)
 *   pos: float64 (M, dim) row-major: the n_primary points of the cell first, then their periodic
 *   images; w: float64 (M) weights (an image carries its source's weight). For every primary
 *   point a and every other point b with 0 < |r_b - r_a| < nbins*dl, adds w_a*w_b to
 *   out_s[sector*nbins + bin] and 1 to out_c[...], bin = floor(|r|/dl) and, if sectors > 1,
 *   sector = floor(theta/pi*sectors) with theta the angle of (r_b - r_a) from x, mod pi. With
 *   out_r (None: not wanted), also adds |r| to out_r[...] (for each bin's pair-weighted mean l).
 *   Ordered pairs: a pair of two primary points counts twice, a primary and an image once.
 *
 *   Cell list with cells of side l_max/R, points sorted by cell; each unordered pair is visited
 *   once (half stencil), pairs of two images skipped: linear in M at fixed l_max. Work is cut
 *   into a fixed number of blocks of cell rows, each summed into its own accumulator, and the
 *   blocks are added in order at the end: the sums do not depend on `threads` (pthreads, the
 *   calling thread included), bit for bit.
 */
typedef struct {
    const double *x[3], *w;
    const unsigned char *prim;
    const Py_ssize_t *start;
    Py_ssize_t nc[3], nbins, sectors, nbt, nblk, rows, rows_per_blk;
    int dim, R, with_r;
    double lmax2, inv_dl;
    double *acc_s, *acc_r;
    int64_t *acc_c;
    Py_ssize_t next;    /* the next block to take (atomic) */
} pair_job;

#define PAIR_CHUNK 256
#ifndef PAIR_R2D
#define PAIR_R2D 3
#endif
#ifndef PAIR_R3D
#define PAIR_R3D 2
#endif

/* point i against the points [j0, j1): distances first (branch-free, into a short list of the
 * hits), then the binning of the hits */
static inline void pair_range(const pair_job *J, Py_ssize_t i, Py_ssize_t j0, Py_ssize_t j1,
                              double *S, int64_t *C, double *Rs) {
    const double xi = J->x[0][i], yi = J->x[1][i], zi = J->dim == 3 ? J->x[2][i] : 0.0;
    const double *X = J->x[0], *Y = J->x[1], *Z = J->x[2], *w = J->w;
    const unsigned char *prim = J->prim;
    const int pi_ = prim[i];
    const double wi = w[i], lmax2 = J->lmax2, inv_dl = J->inv_dl;
    const Py_ssize_t nbins = J->nbins, sectors = J->sectors;
    Py_ssize_t hit[PAIR_CHUNK];
    double hr2[PAIR_CHUNK];
    for (Py_ssize_t jc = j0; jc < j1; jc += PAIR_CHUNK) {
        Py_ssize_t je = jc + PAIR_CHUNK < j1 ? jc + PAIR_CHUNK : j1;
        int n = 0;
        if (J->dim == 3) {
            for (Py_ssize_t j = jc; j < je; j++) {
                double ex = X[j] - xi, ey = Y[j] - yi, ez = Z[j] - zi;
                double r2 = ex * ex + ey * ey + ez * ez;
                hit[n] = j; hr2[n] = r2;
                n += (r2 < lmax2) & (r2 > 0.0);
            }
        } else {
            for (Py_ssize_t j = jc; j < je; j++) {
                double ex = X[j] - xi, ey = Y[j] - yi;
                double r2 = ex * ex + ey * ey;
                hit[n] = j; hr2[n] = r2;
                n += (r2 < lmax2) & (r2 > 0.0);
            }
        }
        for (int h = 0; h < n; h++) {
            Py_ssize_t j = hit[h];
            int mult = pi_ + prim[j];
            if (!mult) continue;              /* two images: neither end is in the cell */
            double r = sqrt(hr2[h]);
            Py_ssize_t k = (Py_ssize_t)(r * inv_dl);
            if (k >= nbins) continue;
            if (sectors > 1) {
                double ex = X[j] - xi, ey = Y[j] - yi;
                if (ey < 0 || (ey == 0 && ex < 0)) { ex = -ex; ey = -ey; }   /* direction mod pi */
                double th = atan2(ey, ex);
                if (th >= M_PI) th -= M_PI;
                Py_ssize_t sct = (Py_ssize_t)(th / M_PI * (double)sectors);
                if (sct >= sectors) sct = sectors - 1;
                k += sct * nbins;
            }
            double pw = wi * w[j];
            if (mult == 2) { pw += pw; r += r; }
            S[k] += pw;
            C[k] += mult;
            if (Rs) Rs[k] += r;
        }
    }
}

static void pair_block(const pair_job *J, Py_ssize_t blk) {
    double *S = J->acc_s + blk * J->nbt, *Rs = J->with_r ? J->acc_r + blk * J->nbt : NULL;
    int64_t *C = J->acc_c + blk * J->nbt;
    const Py_ssize_t nx = J->nc[0], ny = J->nc[1], nz = J->nc[2];
    const int R = J->R;
    const Py_ssize_t *start = J->start;
    Py_ssize_t r0 = blk * J->rows_per_blk, r1 = r0 + J->rows_per_blk;
    if (r1 > J->rows) r1 = J->rows;
    for (Py_ssize_t row = r0; row < r1; row++) {       /* row = kz * ny + ky */
        Py_ssize_t ky = row % ny, kz = row / ny;
        for (Py_ssize_t kx = 0; kx < nx; kx++) {
            Py_ssize_t c = row * nx + kx;
            Py_ssize_t xa = kx - R < 0 ? 0 : kx - R, xb = kx + R >= nx ? nx - 1 : kx + R;
            for (Py_ssize_t i = start[c]; i < start[c + 1]; i++) {
                /* this row: the rest of this cell and the R cells after it, contiguous */
                pair_range(J, i, i + 1, start[row * nx + xb + 1], S, C, Rs);
                /* rows after this one: (dz = 0, dy = 1..R), (dz = 1..R, dy = -R..R) */
                for (int dz = 0; dz <= (J->dim == 3 ? R : 0); dz++) {
                    Py_ssize_t z = kz + dz;
                    if (z >= nz) break;
                    for (int dy = dz ? -R : 1; dy <= R; dy++) {
                        Py_ssize_t y = ky + dy;
                        if (y < 0 || y >= ny) continue;
                        Py_ssize_t rb = (z * ny + y) * nx;
                        pair_range(J, i, start[rb + xa], start[rb + xb + 1], S, C, Rs);
                    }
                }
            }
        }
    }
}

static void *pair_worker(void *arg) {
    pair_job *J = (pair_job *)arg;
    for (;;) {
        Py_ssize_t b = __atomic_fetch_add(&J->next, 1, __ATOMIC_RELAXED);
        if (b >= J->nblk) break;
        pair_block(J, b);
    }
    return NULL;
}

#define PAIR_BLOCKS 64

static PyObject *pair_bins(PyObject *self, PyObject *args) {
    Py_buffer pb, wb, sb, cb, rb_;
    Py_ssize_t np_, dim, nbins, sectors, threads = 1;
    PyObject *r_obj = Py_None;
    double dl;
    if (!PyArg_ParseTuple(args, "y*nny*dnnw*w*|On", &pb, &np_, &dim, &wb, &dl, &nbins, &sectors, &sb, &cb,
                          &r_obj, &threads))
        return NULL;
    int with_r = r_obj != Py_None;
    if (with_r && PyObject_GetBuffer(r_obj, &rb_, PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&pb); PyBuffer_Release(&wb); PyBuffer_Release(&sb); PyBuffer_Release(&cb);
        return NULL;
    }
    const double *pos = (const double *)pb.buf, *w = (const double *)wb.buf;
    double *os = (double *)sb.buf, *oc = (double *)cb.buf, *orr = with_r ? (double *)rb_.buf : NULL;
    Py_ssize_t M = wb.len / (Py_ssize_t)sizeof(double);
    if (sectors < 1) sectors = 1;
    if (threads < 1) threads = 1;
    const Py_ssize_t nbt = nbins * sectors;
    double lmax = dl * (double)nbins;
    int err = 0;
    pair_job J;
    memset(&J, 0, sizeof J);
    Py_ssize_t *start = NULL, *cell = NULL, *fill = NULL;
    double *xs = NULL, *ws = NULL;
    unsigned char *prim = NULL;
    pthread_t *tid = NULL;
    Py_BEGIN_ALLOW_THREADS
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (int d = 0; d < dim; d++) { lo[d] = 1e300; hi[d] = -1e300; }
    for (Py_ssize_t i = 0; i < M; i++)
        for (int d = 0; d < dim; d++) {
            double v = pos[i * dim + d];
            if (v < lo[d]) lo[d] = v;
            if (v > hi[d]) hi[d] = v;
        }
    /* cells of side l_max/R (a hair wider, so that a pair closer than l_max is never R+1 cells
     * apart by rounding); R smaller when the cells would far outnumber the points */
    int R = dim == 3 ? PAIR_R3D : PAIR_R2D;
    Py_ssize_t nc[3] = {1, 1, 1}, ncell = 1;
    double side = lmax;
    for (; R >= 1; R--) {
        side = lmax / R * (1 + 1e-12);
        ncell = 1;
        for (int d = 0; d < dim; d++) {
            nc[d] = (Py_ssize_t)((hi[d] - lo[d]) / side) + 1;
            if (nc[d] < 1) nc[d] = 1;
            ncell *= nc[d];
        }
        if (ncell <= 4 * M + 4096 || R == 1) break;
    }
    start = calloc((size_t)ncell + 1, sizeof(Py_ssize_t));
    cell = malloc((size_t)(M ? M : 1) * sizeof(Py_ssize_t));
    fill = malloc((size_t)ncell * sizeof(Py_ssize_t));
    xs = malloc((size_t)(M ? M : 1) * 3 * sizeof(double));
    ws = malloc((size_t)(M ? M : 1) * sizeof(double));
    prim = malloc((size_t)(M ? M : 1));
    if (!start || !cell || !fill || !xs || !ws || !prim) { err = 1; goto out; }
    for (Py_ssize_t i = 0; i < M; i++) {
        Py_ssize_t c = 0;
        for (int d = dim - 1; d >= 0; d--) {
            Py_ssize_t k = (Py_ssize_t)((pos[i * dim + d] - lo[d]) / side);
            if (k >= nc[d]) k = nc[d] - 1;
            c = c * nc[d] + k;
        }
        cell[i] = c;
        start[c + 1]++;
    }
    for (Py_ssize_t c = 0; c < ncell; c++) start[c + 1] += start[c];
    memcpy(fill, start, (size_t)ncell * sizeof(Py_ssize_t));
    for (Py_ssize_t i = 0; i < M; i++) {       /* counting sort: structure of arrays by cell */
        Py_ssize_t q = fill[cell[i]]++;
        for (int d = 0; d < dim; d++) xs[d * M + q] = pos[i * dim + d];
        ws[q] = w[i];
        prim[q] = i < np_;
    }
    J.x[0] = xs; J.x[1] = xs + M; J.x[2] = xs + 2 * M;
    J.w = ws; J.prim = prim; J.start = start;
    memcpy(J.nc, nc, sizeof nc);
    J.nbins = nbins; J.sectors = sectors; J.nbt = nbt; J.dim = (int)dim; J.R = R; J.with_r = with_r;
    J.lmax2 = lmax * lmax; J.inv_dl = 1.0 / dl;
    J.rows = nc[1] * nc[2];
    /* a fixed number of blocks (not the thread count), each with its own accumulator */
    Py_ssize_t nblk = PAIR_BLOCKS, cap = (Py_ssize_t)((64 << 20) / (24 * (nbt ? nbt : 1)));
    if (nblk > cap) nblk = cap;
    if (nblk > J.rows) nblk = J.rows;
    if (nblk < 1) nblk = 1;
    J.rows_per_blk = (J.rows + nblk - 1) / nblk;
    J.nblk = (J.rows + J.rows_per_blk - 1) / J.rows_per_blk;
    J.acc_s = calloc((size_t)(J.nblk * nbt), sizeof(double));
    J.acc_c = calloc((size_t)(J.nblk * nbt), sizeof(int64_t));
    J.acc_r = with_r ? calloc((size_t)(J.nblk * nbt), sizeof(double)) : NULL;
    if (!J.acc_s || !J.acc_c || (with_r && !J.acc_r)) { err = 1; goto out; }
    if (threads > J.nblk) threads = J.nblk;
    tid = malloc((size_t)threads * sizeof(pthread_t));
    Py_ssize_t started = 0;
    if (tid)
        for (; started < threads - 1; started++)
            if (pthread_create(&tid[started], NULL, pair_worker, &J)) break;   /* fewer threads: same sums */
    pair_worker(&J);
    for (Py_ssize_t t = 0; t < started; t++) pthread_join(tid[t], NULL);
    for (Py_ssize_t b = 0; b < J.nblk; b++)      /* blocks in order: independent of threads */
        for (Py_ssize_t k = 0; k < nbt; k++) {
            os[k] += J.acc_s[b * nbt + k];
            oc[k] += (double)J.acc_c[b * nbt + k];
            if (with_r) orr[k] += J.acc_r[b * nbt + k];
        }
out:
    free(start); free(cell); free(fill); free(xs); free(ws); free(prim); free(tid);
    free(J.acc_s); free(J.acc_c); free(J.acc_r);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&pb); PyBuffer_Release(&wb); PyBuffer_Release(&sb); PyBuffer_Release(&cb);
    if (with_r) PyBuffer_Release(&rb_);
    if (err) return PyErr_NoMemory();
    Py_RETURN_NONE;
}


/* scan_frame(data, names_line, count_item, ncols, out[, threads]) -> a tuple by its first item:
 *   (0, step, n, bounds, triclinic, consumed, body_bytes): one whole frame of a LAMMPS text dump
 *      in its usual form was read from the start of data: "ITEM: TIMESTEP", the step (an optional
 *      '-' and up to 18 digits), "ITEM: " count_item, the count (up to 18 digits), "ITEM: BOX
 *      BOUNDS ..." and its three rows of 2 or 3 numbers (bounds: their 6 or 9 values in order;
 *      triclinic: the item holds the word "xy"), the body header line equal to names_line byte
 *      for byte, then n rows of ncols numbers parsed into out (as parse_table does). consumed:
 *      its bytes, through the last row's newline; it spans 9 + n lines.
 *   (1,): data ends before the frame does (read more of the file, or take the general path);
 *   (2, n): the frame holds n rows: out (None, or another size) must hold n * ncols values;
 *      given only when data can hold the n rows (2 bytes a value), so n is never a bare claim;
 *   (3,): anything else (another item, another layout, a bad number, a short frame, a count
 *      past 2^31 - 1): nothing is taken, the reader's general path reads the frame and words
 *      any error. The fast path accepts only what that path reads the same way.
 */
static const char *line_end(const char *p, const char *end) {
    const char *q = memchr(p, '\n', (size_t)(end - p));
    return q;
}

static int read_count_line(const char **pp, const char *end, int allow_sign, long long *v) {
    const char *p = *pp, *e = line_end(p, end);
    if (!e) return 1;
    int neg = 0;
    if (allow_sign && p < e && *p == '-') { neg = 1; p++; }
    if (p == e || e - p > 18) return 3;
    long long x = 0;
    for (; p < e; p++) {
        if ((unsigned)(*p - '0') >= 10) return 3;
        x = x * 10 + (*p - '0');
    }
    *v = neg ? -x : x;
    *pp = e + 1;
    return 0;
}

static int expect_line(const char **pp, const char *end, const char *text, size_t len) {
    const char *p = *pp;
    if ((size_t)(end - p) < len + 1) return memcmp(p, text, (size_t)(end - p) < len ? (size_t)(end - p) : len) ? 3 : 1;
    if (memcmp(p, text, len) != 0 || p[len] != '\n') return 3;
    *pp = p + len + 1;
    return 0;
}

static PyObject *scan_frame(PyObject *self, PyObject *args) {
    Py_buffer in, nl, ci;
    PyObject *outobj;
    Py_ssize_t ncols, threads = 1;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*y*nO|n", &in, &nl, &ci, &ncols, &outobj, &threads)) return NULL;
    const char *lo = (const char *)in.buf, *end = lo + in.len, *p = lo;
    PyObject *ret = NULL;
    int st = 0;
    long long step = 0, n = 0;
    double bounds[9];
    int k = 0, triclinic = 0;
    char item[96];
    if ((st = expect_line(&p, end, "ITEM: TIMESTEP", 14))) goto status;
    if ((st = read_count_line(&p, end, 1, &step))) goto status;
    if (ci.len > 80) { st = 3; goto status; }
    memcpy(item, "ITEM: ", 6); memcpy(item + 6, ci.buf, (size_t)ci.len);
    if ((st = expect_line(&p, end, item, 6 + (size_t)ci.len))) goto status;
    if ((st = read_count_line(&p, end, 0, &n))) goto status;
    if (n > 2147483647LL) { st = 3; goto status; }
    {   /* ITEM: BOX BOUNDS ... */
        const char *e = line_end(p, end);
        if (!e) { st = (size_t)(end - p) >= 16 && memcmp(p, "ITEM: BOX BOUNDS", 16) ? 3 : 1; goto status; }
        if (e - p < 16 || memcmp(p, "ITEM: BOX BOUNDS", 16) != 0) { st = 3; goto status; }
        for (const char *t = p + 16; t < e; t++)   /* printable ASCII only: words split at ' ' */
            if ((unsigned char)*t < 0x20 || (unsigned char)*t >= 0x7F) { st = 3; goto status; }
        for (const char *t = p + 6; t < e; ) {     /* the item's words, "BOX" and "BOUNDS..." too */
            while (t < e && *t == ' ') t++;
            const char *w = t;
            while (t < e && *t != ' ') t++;
            if (t - w == 2 && w[0] == 'x' && w[1] == 'y') triclinic = 1;
        }
        p = e + 1;
        for (int r = 0; r < 3; r++) {
            e = line_end(p, end);
            if (!e) { st = 1; goto status; }
            int c = 0;
            for (const char *t = p; t < e; t++)   /* plain decimal tokens only (inf, nan: the general path) */
                if (!((unsigned)(*t - '0') < 10 || *t == ' ' || *t == '.' || *t == '-' || *t == '+' || *t == 'e' || *t == 'E')) {
                    st = 3; goto status;
                }
            while (p < e) {
                if (*p == ' ') { p++; continue; }
                if (c == 3) { st = 3; goto status; }
                const char *q = parse_number(p, e, &bounds[3 * r + c]);
                if (!q || (q < e && *q != ' ')) { st = 3; goto status; }
                p = q; c++;
            }
            if (c < 2 || (r && c != k)) { st = 3; goto status; }
            k = c;
            p = e + 1;
        }
    }
    if ((st = expect_line(&p, end, (const char *)nl.buf, (size_t)nl.len))) goto status;
    {   /* the body: complete lines only */
        const char *last = p < end ? memrchr(p, '\n', (size_t)(end - p)) : NULL;
        Py_ssize_t avail = last ? last + 1 - p : 0;
        if ((double)avail < 2.0 * (double)ncols * (double)n) { st = 1; goto status; }
        Py_buffer ob;
        int have_out = outobj != Py_None;
        if (have_out && PyObject_GetBuffer(outobj, &ob, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) < 0) goto fail;
        if (!have_out || ob.len / 8 != n * ncols) {
            if (have_out) PyBuffer_Release(&ob);
            ret = Py_BuildValue("(iL)", 2, n);
            goto release;
        }
        Py_ssize_t rows = 0, consumed = 0, bad = -1;
        const char *why = "";
        if (simd_level < 0) simd_level = simd_available();
        const int simd = simd_level;
        if (n > 0) {
            Py_BEGIN_ALLOW_THREADS
            parse_core(lo, p, avail, ncols, (double *)ob.buf, (Py_ssize_t)(n * ncols), (Py_ssize_t)n, threads,
                       simd, &rows, &consumed, &bad, &why);
            Py_END_ALLOW_THREADS
        }
        PyBuffer_Release(&ob);
        if (bad >= 0) { st = 3; goto status; }
        if (rows < n) { st = 1; goto status; }    /* the complete lines end before the n-th row */
        PyObject *bt = PyTuple_New(3 * k);
        if (!bt) goto fail;
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < k; c++) {
                PyObject *f = PyFloat_FromDouble(bounds[3 * r + c]);
                if (!f) { Py_DECREF(bt); goto fail; }
                PyTuple_SET_ITEM(bt, k * r + c, f);
            }
        ret = Py_BuildValue("(iLLNinn)", 0, step, n, bt, triclinic, (Py_ssize_t)(p + consumed - lo), consumed);
        goto release;
    }
status:
    ret = st == 1 ? Py_BuildValue("(i)", 1) : Py_BuildValue("(i)", 3);
    goto release;
fail:
    ret = NULL;
release:
    PyBuffer_Release(&in); PyBuffer_Release(&nl); PyBuffer_Release(&ci);
    return ret;
}


/* frame_ok(block, radius, mass, id, id2) -> True when a parsed frame certainly passes
 * readers.frame_defect's array checks, False when it may not (frame_defect then finds and words
 * the reason): one pass instead of numpy's several. block: the frame's C-contiguous float64 block
 * (None: False), every value finite. radius, mass: 1-D float64 arrays (any stride) or None, every
 * value > 0. id alone (id2 None): grain ids, integers 1 to 2^31 - 1, none repeated; id and id2:
 * contact ids, the same range, id != id2, no pair twice; both None: no id check. Ids whose sum
 * passes 2^53, or grain ids spread over more than 64 n + 4096, are left to frame_defect. Plain
 * arguments, no tuples: a frame's checks allocate nothing. */
typedef struct { Py_buffer b; Py_ssize_t n, stride; } col_view;

static int col_get(PyObject *o, col_view *c) {
    if (PyObject_GetBuffer(o, &c->b, PyBUF_STRIDES | PyBUF_FORMAT) < 0) return -1;
    if (c->b.ndim != 1 || c->b.itemsize != 8 || !c->b.format || strcmp(c->b.format, "d") != 0) {
        PyBuffer_Release(&c->b);
        PyErr_SetString(PyExc_TypeError, "frame_ok: columns must be 1-D float64 arrays");
        return -1;
    }
    c->n = c->b.shape[0]; c->stride = c->b.strides[0];
    return 0;
}

#define COL(c, i) (*(const double *)((const char *)(c).b.buf + (i) * (c).stride))

static PyObject *frame_ok(PyObject *self, PyObject *args) {
    PyObject *blk, *pobj[2], *iobj[2];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOO", &blk, &pobj[0], &pobj[1], &iobj[0], &iobj[1])) return NULL;
    if (blk == Py_None) Py_RETURN_FALSE;
    PyObject *pos[2], *ids[2];
    Py_ssize_t npos = 0, nid = 0;
    for (int j = 0; j < 2; j++) if (pobj[j] != Py_None) pos[npos++] = pobj[j];
    if (iobj[0] != Py_None) { ids[nid++] = iobj[0]; if (iobj[1] != Py_None) ids[nid++] = iobj[1]; }
    Py_buffer bb;
    if (PyObject_GetBuffer(blk, &bb, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    if (bb.itemsize != 8 || !bb.format || strcmp(bb.format, "d") != 0) {
        PyBuffer_Release(&bb);
        PyErr_SetString(PyExc_TypeError, "frame_ok: the block must be float64");
        return NULL;
    }
    col_view cp[2], ci[2];
    int got_p = 0, got_i = 0, err = 0;
    for (; got_p < npos; got_p++) if (col_get(pos[got_p], &cp[got_p]) < 0) { err = 1; break; }
    if (!err) for (; got_i < nid; got_i++) if (col_get(ids[got_i], &ci[got_i]) < 0) { err = 1; break; }
    int ok = !err;
    if (ok) {
        Py_BEGIN_ALLOW_THREADS
        const double *v = (const double *)bb.buf;
        Py_ssize_t nv = bb.len / 8;
        /* finite: the exponent bits (in the high 32-bit word of each little-endian double) not
         * all ones (inf, NaN); 32-bit compares without a branch, so SSE2 vectorises it */
        const uint32_t *w = (const uint32_t *)v;
        uint32_t nonfinite = 0;
        for (Py_ssize_t i = 0; i < nv; i++) nonfinite |= (w[2 * i + 1] & 0x7FF00000u) == 0x7FF00000u;
        if (nonfinite) ok = 0;
        for (int c = 0; ok && c < npos; c++)
            for (Py_ssize_t i = 0; i < cp[c].n; i++) if (!(COL(cp[c], i) > 0.0)) { ok = 0; break; }
        Py_ssize_t n = nid ? ci[0].n : 0;
        for (int c = 1; ok && c < nid; c++) if (ci[c].n != n) ok = 0;
        double hi = 0.0, sum = 0.0;
        for (int c = 0; ok && c < nid; c++)
            for (Py_ssize_t i = 0; i < n; i++) {
                double x = COL(ci[c], i);
                if (!(x >= 1.0 && x <= 2147483647.0) || x != (double)(int64_t)x) { ok = 0; break; }
                if (x > hi) hi = x;
                sum += x;
            }
        if (ok && sum > 9007199254740992.0) ok = 0;
        if (ok && nid == 1 && n > 0) {            /* grain ids: a bitmap of the ids seen */
            if (hi > 64.0 * (double)n + 4096.0) ok = 0;
            else {
                size_t words = ((size_t)hi >> 6) + 1;
                uint64_t *seen = calloc(words, 8);
                if (!seen) ok = 0;
                else {
                    for (Py_ssize_t i = 0; i < n; i++) {
                        uint64_t id = (uint64_t)COL(ci[0], i), bit = 1ULL << (id & 63);
                        if (seen[id >> 6] & bit) { ok = 0; break; }
                        seen[id >> 6] |= bit;
                    }
                    free(seen);
                }
            }
        } else if (ok && nid == 2 && n > 0) {     /* contact pairs: open addressing on (min, max) */
            size_t size = 16;
            while (size < 2 * (size_t)n) size <<= 1;
            uint64_t *tab = calloc(size, 8);      /* 0: empty (a key is never 0: ids >= 1) */
            if (!tab) ok = 0;
            else {
                for (Py_ssize_t i = 0; i < n; i++) {
                    uint64_t a = (uint64_t)COL(ci[0], i), b = (uint64_t)COL(ci[1], i);
                    if (a == b) { ok = 0; break; }
                    uint64_t key = a < b ? (a << 31) | b : (b << 31) | a;
                    size_t h = (size_t)((key * 0x9E3779B97F4A7C15ULL) >> 20) & (size - 1);
                    while (tab[h] && tab[h] != key) h = (h + 1) & (size - 1);
                    if (tab[h]) { ok = 0; break; }
                    tab[h] = key;
                }
                free(tab);
            }
        }
        Py_END_ALLOW_THREADS
    }
    for (int c = 0; c < got_p; c++) PyBuffer_Release(&cp[c].b);
    for (int c = 0; c < got_i; c++) PyBuffer_Release(&ci[c].b);
    PyBuffer_Release(&bb);
    if (err) return NULL;
    return PyBool_FromLong(ok);
}

/* set_simd(level) -> the level in use: -1 the best the CPU has, 0 the portable parser, 1 AVX2
 * (refused when the CPU lacks it); simd() -> the level in use. For tests and benches. */
static PyObject *set_simd(PyObject *self, PyObject *args) {
    int level;
    if (!PyArg_ParseTuple(args, "i", &level)) return NULL;
    int have = simd_available();
    if (level < 0) level = have;
    if (level > have) { PyErr_Format(PyExc_ValueError, "SIMD level %d not available on this CPU (best: %d)", level, have); return NULL; }
    simd_level = level;
    return PyLong_FromLong(simd_level);
}

static PyObject *simd(PyObject *self, PyObject *noargs) {
    if (simd_level < 0) simd_level = simd_available();
    return PyLong_FromLong(simd_level);
}

static PyMethodDef methods[] = {
    {"scan_frame", scan_frame, METH_VARARGS, "scan_frame(data, names_line, count_item, ncols, out[, threads]) -> (status, ...): one frame of a text dump in its usual form"},
    {"frame_ok", frame_ok, METH_VARARGS, "frame_ok(block, radius, mass, id, id2) -> True when the frame passes frame_defect's array checks"},
    {"set_simd", set_simd, METH_VARARGS, "set_simd(level) -> level: -1 the best available, 0 portable, 1 AVX2"},
    {"simd", simd, METH_NOARGS, "simd() -> the token parser in use: 0 portable, 1 AVX2"},
    {"parse_table", parse_table, METH_VARARGS, "parse_table(data, ncols, out, max_rows[, threads]) -> (nrows, consumed, bad_line, why)"},
    {"pair_bins", pair_bins, METH_VARARGS, "pair_bins(pos, n_primary, dim, w, dl, nbins, sectors, out_s, out_c[, out_r, threads])"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, methods};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
