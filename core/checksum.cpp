#include "core/checksum.h"

#include <openssl/evp.h>

#include "core/error.h"

namespace iaknn {

struct Sha256::Impl {
  EVP_MD_CTX* ctx = nullptr;
  bool done = false;
};

Sha256::Sha256() : impl_(std::make_unique<Impl>()) {
  impl_->ctx = EVP_MD_CTX_new();
  if (!impl_->ctx || EVP_DigestInit_ex(impl_->ctx, EVP_sha256(), nullptr) != 1) {
    throw RuntimeFailure("OpenSSL: cannot initialise SHA-256");
  }
}

Sha256::~Sha256() { EVP_MD_CTX_free(impl_->ctx); }

Sha256& Sha256::update(const void* data, std::size_t bytes) {
  if (impl_->done) throw RuntimeFailure("Sha256::update after hex()");
  if (bytes > 0 && EVP_DigestUpdate(impl_->ctx, data, bytes) != 1) throw RuntimeFailure("OpenSSL: SHA-256 update failed");
  return *this;
}

std::string Sha256::hex() {
  if (impl_->done) throw RuntimeFailure("Sha256::hex called twice");
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_DigestFinal_ex(impl_->ctx, md, &len) != 1) throw RuntimeFailure("OpenSSL: SHA-256 final failed");
  impl_->done = true;
  static const char* digits = "0123456789abcdef";
  std::string out(2 * len, '0');
  for (unsigned int i = 0; i < len; ++i) {
    out[2 * i] = digits[md[i] >> 4];
    out[2 * i + 1] = digits[md[i] & 15];
  }
  return out;
}

}  // namespace iaknn
