// The model-kind registry: names, manifest kinds and what each kind can do, in one table.
#include "core/service/model_kinds.h"

#include <string>

#include <gtest/gtest.h>

#include "core/service/codec_loader.h"
#include "core/service/model_trainer.h"

namespace meshae {
namespace {

TEST(ModelKindsTest, EveryKindIsItsOwnEntryAndParsesBackFromItsName) {
  ASSERT_EQ(ModelKinds().size(), 4u);
  for (size_t i = 0; i < ModelKinds().size(); ++i) {
    const ModelKindInfo& k = ModelKinds()[i];
    EXPECT_EQ(static_cast<size_t>(k.kind), i) << k.name;  // enum order, so KindInfo is an index
    EXPECT_EQ(&KindInfo(k.kind), &k);
    EXPECT_EQ(ParseModelKind(k.name).value(), k.kind);
    EXPECT_NE(k.train, nullptr) << k.name;
    // Every kind serves something: codes through its codec loader, or matches through its matcher loader.
    EXPECT_TRUE(k.serves_codes || k.serves_matches) << k.name;
    EXPECT_EQ(k.serves_codes, k.load != nullptr) << k.name;
    EXPECT_EQ(k.serves_codes, k.arithmetic != nullptr) << k.name;
    EXPECT_EQ(k.serves_matches, k.load_matcher != nullptr) << k.name;
    EXPECT_FALSE(k.summary.empty());
  }
  EXPECT_EQ(ModelKindName(ModelKind::kGlobalPooling), "global-pooling");
  EXPECT_EQ(ModelKindNames(), "linear, autoencoder, global-pooling, matcher");
  EXPECT_FALSE(KindInfo(ModelKind::kMatcher).needs_basis);
  EXPECT_TRUE(KindInfo(ModelKind::kMatcher).matcher_options);
  EXPECT_FALSE(KindInfo(ModelKind::kMatcher).serves_codes);
  EXPECT_TRUE(KindInfo(ModelKind::kAutoencoder).learned);
  EXPECT_FALSE(KindInfo(ModelKind::kLinear).learned);
  EXPECT_TRUE(KindInfo(ModelKind::kLinear).decoder_detail);
  EXPECT_EQ(KindInfo(ModelKind::kAutoencoder).files.size(), 1u);
  EXPECT_TRUE(KindInfo(ModelKind::kLinear).files.empty());
}

TEST(ModelKindsTest, UnknownNamesAreRefusedListingTheKinds) {
  const absl::Status s = ParseModelKind("transformer").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("linear, autoencoder, global-pooling"), std::string::npos) << s;
  EXPECT_FALSE(ParseModelKind("Autoencoder").ok());  // names are exact
  EXPECT_LT(ParseModelKind(std::string(100000, 'x')).status().message().size(), 200u);
}

TEST(ModelKindsTest, AStoredVersionsKindComesFromItsManifest) {
  ModelManifest m;
  m.name = "m";
  m.version = 2;
  m.kind = "linear";
  EXPECT_EQ(StoredModelKind(m).value(), ModelKind::kLinear);
  m.kind = "autoencoder";
  m.config_json = R"({"pooling": "spectral", "width": 16})";
  EXPECT_EQ(StoredModelKind(m).value(), ModelKind::kAutoencoder);
  m.config_json = R"({"pooling": "global"})";
  EXPECT_EQ(StoredModelKind(m).value(), ModelKind::kGlobalPooling);
  m.config_json = R"({"width": 16})";  // written before the pooling was recorded: spectral
  EXPECT_EQ(StoredModelKind(m).value(), ModelKind::kAutoencoder);
  m.config_json = R"({"pooling": "average"})";
  EXPECT_EQ(StoredModelKind(m).status().code(), absl::StatusCode::kInvalidArgument);
  m.config_json = "[1, 2]";
  EXPECT_EQ(StoredModelKind(m).status().code(), absl::StatusCode::kInvalidArgument);
  m.kind = "transformer";
  const absl::Status unknown = StoredModelKind(m).status();
  EXPECT_EQ(unknown.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(unknown.message().find("version 2"), std::string::npos) << unknown;
  // Serving asks the same registry.
  EXPECT_EQ(ServedArithmetic(m).status().code(), absl::StatusCode::kFailedPrecondition);
  m.kind = "linear";
  EXPECT_EQ(ServedArithmetic(m).value(), "double");
}

}  // namespace
}  // namespace meshae
