// SHA-256 against the FIPS 180-2 example digests.
#include "core/checksum.h"

#include <gtest/gtest.h>

#include <string>

namespace iaknn {
namespace {

TEST(Sha256, MatchesTheStandardsExamples) {
  EXPECT_EQ(sha256Hex("", 0), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256Hex("abc", 3), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  EXPECT_EQ(sha256Hex(two_blocks.data(), two_blocks.size()),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, IncrementalEqualsOneShot) {
  const std::string a(1000003, 'a');
  Sha256 h;
  for (std::size_t i = 0; i < a.size(); i += 4096) h.update(a.data() + i, std::min<std::size_t>(4096, a.size() - i));
  EXPECT_EQ(h.hex(), sha256Hex(a.data(), a.size()));
  Sha256 spent;
  spent.hex();
  EXPECT_ANY_THROW(spent.update("x"));
}

}  // namespace
}  // namespace iaknn
